"""Conformance with the original AGM, replayed from recorded data.

tests/conformance/original.json holds what the original AGGLPlanner (run by
tools/oracle.py under Python 2.7) answered on three sets of cases: the
construct cases (tests/conformance/constructs/), the random cases of
tools/conformance_gen.py (seed and count recorded; regenerated here) and the
AGM corpus (../shared/agm-corpus).  Each case is planned here and compared as
the oracle compares: the same solvability and, where the original found a
plan, a cost no higher.  The original's "unsolvable" is bounded by its world
growth limit, so there the project is given the same bound.  A few constructs
differ on purpose (docs/semantics.md, "Where the original is not followed"):
tests/conformance/divergences.json says how, and the test holds the
project to that.

With a checkout of the original, `tools/oracle.py --check
tests/conformance/original.json` re-runs it and confirms every record.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from agm.aggl import GrammarError
from agm.mission import MissionError
from agm.model import ModelError
from agm.planner import plan
from agm.problem import load_problem

ROOT = Path(__file__).resolve().parent.parent
DATA = json.loads((ROOT / "tests" / "conformance" / "original.json").read_text())
DIVERGENCES = json.loads((ROOT / "tests" / "conformance" / "divergences.json").read_text())["cases"]
sys.path.insert(0, str(ROOT / "tools"))
from oracle import compare

CORPUS = ROOT.parent / "shared" / "agm-corpus"
TIME_LIMIT = 20.0


def project(grammar, world, mission, include=(), bound=None, time_limit=TIME_LIMIT) -> dict:
    """The project's answer in the oracle's terms."""
    try:
        pb = load_problem(grammar, world, mission, list(include))
    except (GrammarError, ModelError, MissionError) as e:
        return {"outcome": "error", "message": str(e), "plan": []}
    kw = {} if bound is None else {"max_new_symbols": bound}
    res = plan(pb.grammar, pb.world, pb.mission, time_limit=time_limit, **kw)
    outcome = {"bound reached": "bound", "cancelled": "timeout"}.get(res.status.value, res.status.value)
    return {"outcome": outcome, "length": len(res.steps), "cost": res.cost, "bound": bound,
            "plan": [{"hierarchical": s.hierarchical} for s in res.steps], "message": res.message}


def check(case: dict, grammar, world, mission, include=()):
    orig = case["original"]
    # The original's "unsolvable" means "none within +bound symbols": plan under that bound too.
    bound = orig.get("bound") if orig["outcome"] == "unsolvable" else None
    got = project(grammar, world, mission, include, bound)
    want = DIVERGENCES.get(case["case"])
    if want is not None:
        assert got["outcome"] == want["project"], (case["case"], want["why"], got)
        if want.get("cost") is not None:
            assert got["cost"] == pytest.approx(want["cost"]), (case["case"], got)
        return
    agree, why = compare(orig, got)
    assert agree is not False, f"{case['case']}: {why}"
    if orig["outcome"] == "solved":
        assert agree, f"{case['case']}: {why}"


@pytest.mark.parametrize("case", DATA["constructs"], ids=lambda c: c["case"])
def test_construct(case):
    d = ROOT / "tests" / "conformance" / case["case"]
    check(case, d / "grammar.aggl", d / "world.xml", d / "mission.aggt")


@pytest.fixture(scope="module")
def random_cases(tmp_path_factory):
    spec = DATA["random"]
    out = tmp_path_factory.mktemp("conformance")
    subprocess.run([sys.executable, str(ROOT / "tools" / "conformance_gen.py"), "--seed", str(spec["seed"]),
                    "--count", str(spec["count"]), "--out", str(out)], check=True, capture_output=True)
    return out


@pytest.mark.slow
def test_random_cases_agree_with_the_original(random_cases):
    spec = DATA["random"]
    assert len(spec["cases"]) == spec["count"] >= 500
    solved = 0
    for case in spec["cases"]:
        d = random_cases / case["case"]
        check(case, d / "grammar.aggl", d / "world.xml", d / "mission.aggt")
        solved += case["original"]["outcome"] == "solved"
    assert solved >= spec["count"] // 3  # both kinds of answer are exercised


@pytest.mark.slow
@pytest.mark.corpus
@pytest.mark.parametrize("case", DATA["corpus"], ids=lambda c: c["case"])
def test_corpus_case(case):
    if not CORPUS.is_dir():
        pytest.skip(f"the corpus is not at {CORPUS}")
    if case["original"]["outcome"] not in ("solved", "unsolvable"):
        pytest.skip(f"the original gave no verdict: {case['original']['outcome']}")
    check(case, *(CORPUS / case[k] for k in ("grammar", "world", "mission")),
          include=[str(CORPUS / i) for i in case.get("include", [])])


def test_every_divergence_is_a_recorded_case():
    recorded = {c["case"] for c in DATA["constructs"] + DATA["corpus"]}
    assert set(DIVERGENCES) <= recorded


def fd_cases():
    """The construct cases and every fifth random case (Fast Downward costs ~0.3 s a run)."""
    out = [(c["case"], ROOT / "tests" / "conformance" / c["case"]) for c in DATA["constructs"]]
    return out + [(c["case"], None) for c in DATA["random"]["cases"][::5]]


@pytest.mark.slow
@pytest.mark.parametrize("name, where", fd_cases(), ids=lambda v: v if isinstance(v, str) else "")
def test_fast_downward_agrees_with_native(name, where, random_cases):
    from agm.fastdownward import solve
    from agm.plans import Status
    d = where or random_cases / name
    try:
        pb = load_problem(d / "grammar.aggl", d / "world.xml", d / "mission.aggt")
    except (GrammarError, ModelError, MissionError):
        pytest.skip("the case does not load")
    if any(r.hierarchical for r in pb.grammar.rules.values()):
        pytest.skip("the PDDL export has no hierarchical rules")
    native = plan(pb.grammar, pb.world, pb.mission, time_limit=TIME_LIMIT)
    fd = solve(pb.grammar, pb.world, pb.mission, time_limit=TIME_LIMIT)
    if fd.status is Status.UNSUPPORTED:
        pytest.skip(f"not expressible in PDDL: {fd.message[:120]}")
    assert fd.solved == native.solved, (name, native.status, fd.status, fd.message)
    if fd.solved:
        assert fd.cost == pytest.approx(native.cost), (name, native.steps, fd.steps)
