"""Run the original AGM corpus (../shared/agm-corpus): load every grammar,
solve every mission, replay every reference plan; print or write the table.

    python tools/corpus.py [--corpus DIR] [--markdown docs/corpus.md] [--time-limit S]

The manifest below pairs each grammar with its worlds and missions, the way
the original's directories do.  Grammars that cannot load say why in
REFUSED; the test suite checks these reasons stay true.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from agm.aggl import GrammarError, load_grammar, load_mission
from agm.mission import Goal, check_constants
from agm.planner import plan
from agm.plans import load_plan
from agm.problem import align_types
from agm.rewrite import Engine
from agm.state import State
from agm.worldio import load_world

DEFAULT_CORPUS = ROOT.parent / "shared" / "agm-corpus"


@dataclass
class Case:
    grammar: str
    world: str
    mission: str
    plan: str | None = None     # the original's reference plan, if any
    include: str | None = None  # extra include directory


# Grammars the corpus has that cannot load, and why (checked by the tests).
REFUSED = {
    "AGGLPlanner/example_HRI/clean_table_hard_combo/HRI.aggl":
        "combo rule 'MOVEtoCLEAN': rule 'setTableClean' has no variable 'sr'",
    "examples/egg/grammar.aggl": "included file 'general.aggl' not found",
    "examples/egg/grammar_combo.aggl": "included file 'general.aggl' not found",
    "examples/egg/grammar_no_hierarchy.aggl": "included file 'general.aggl' not found",
    "examples/hri/domain_combo.aggl": "combo rule 'findGrannyAndDeliver' uses unknown rule 'deliverObject'",
    "examples/hri/domain_hierarchical.aggl":
        "combo rule 'findGrannyAndDeliver' uses unknown rule 'deliverObject'",
    "examples/unstable/domain.aggl": "combo rule 'reachAndGrasp': rule 'graspObject' has no variable 'status'",
    "examples/unstable/hierarchical.aggl": "syntax error: found 'recognizeObjFails', expected",
    "examples/workingCopy/domain.aggl":
        "combo rule 'reachAndGrasp': rule 'graspObject' has no variable 'status'",
    "examples/workingCopy/domain_combo.aggl":
        "combo rule 'reachAndGrasp': rule 'graspObject' has no variable 'status'",
    "examples/workingCopy/domain_hierarchical.aggl":
        "combo rule 'reachAndGrasp': rule 'graspObject' has no variable 'status'",
}

H = "AGGLPlanner/example_HRI"
E = "examples"
HRI_TESTS = [("deliver/deliverKnown/initialModel.xml", f"deliver/deliverKnown/target{i}.xml") for i in range(3)] + [
    ("deliver/moveObject/initialModel.xml", "deliver/moveObject/target.xml"),
    ("grasp/initialModel1.xml", "grasp/target1.xml"),
    ("grasp/initialModel2.xml", "grasp/target2.xml"),
    ("navigation/hallToPatio/initialModel.xml", "navigation/hallToPatio/target.xml"),
    ("perception/findGranny/initialModel.xml", "perception/findGranny/target.xml"),
]

CASES: list[Case] = (
    [Case(f"{H}/clean_table_easy/HRI.aggl", f"{H}/clean_table_easy/init.xml", f"{H}/clean_table_easy/target{i}.xml",
          f"{H}/clean_table_easy/target{i}.plan" if i in (2, 3) else None) for i in range(4)]
    + [Case(f"{H}/clean_table_hard/HRI.aggl", f"{H}/clean_table_hard/init.xml", f"{H}/clean_table_hard/target.xml",
            f"{H}/clean_table_hard/result.plan")]
    + [Case(f"{E}/basic/grammar.aggl", f"{E}/basic/initialModel.xml", f"{E}/basic/targetModel.aggt")]
    + [Case(f"{E}/workingCopy/egg/{g}", f"{E}/workingCopy/egg/init{i}.xml", f"{E}/workingCopy/egg/goal{i}.xml")
       for g in ("grammar.aggl", "grammar_no_hierarchy.aggl", "grammar_combo.aggl") for i in ("", "0", "1")]
    + [Case(f"{E}/egg/grammar.aggl", f"{E}/egg/init.xml", f"{E}/egg/goal.xml", f"{E}/egg/p0.plan",
            include=f"{E}/workingCopy/egg")]
    + [Case(f"{E}/ejemplosMer/crearSimbolos/crearFigurasGrammar.aggl",
            f"{E}/ejemplosMer/crearSimbolos/ejemploSencillo_2/AGGL/init.xml",
            f"{E}/ejemplosMer/crearSimbolos/ejemploSencillo_2/AGGL/objetivo.xml")]
    + [Case(f"{E}/{d}/domain.aggl", f"{E}/{d}/init{i}.xml", f"{E}/{d}/goal{i}.xml")
       for d in ("logistics", "logisticsTyped") for i in ("", "0", "1", "2")]
    + [Case(f"{E}/hri/{g}", f"{E}/hri/planningTests/{w}", f"{E}/hri/planningTests/{m}")
       for g in ("domain_basic.aggl", "domain.aggl") for w, m in HRI_TESTS]
    + [Case(f"{E}/hri/domain_basic.aggl", f"{E}/hri/planningTests/hri/coffee/initialModel.xml",
            f"{E}/hri/planningTests/hri/coffee/target{i}.xml") for i in range(7)]
    + [Case(f"{E}/makeMeCoffee/{g}", f"{E}/makeMeCoffee/{w}", f"{E}/makeMeCoffee/{m}")
       for g in ("domain_basic.aggl", "domain.aggl") for w, m in HRI_TESTS]
    + [Case(f"{E}/makeMeCoffee/navigation/oneStep/domain.aggl", f"{E}/makeMeCoffee/navigation/oneStep/initialModel.xml",
            f"{E}/makeMeCoffee/navigation/oneStep/target.xml")]
    + [Case(f"{E}/workingCopy/domain_basic.aggl", f"{E}/workingCopy/initialModel.xml", f"{E}/workingCopy/target6.xml")]
)


@dataclass
class Row:
    case: Case
    rules: int | str
    status: str
    length: int | None = None
    cost: float | None = None
    seconds: float | None = None
    reference: str = ""
    note: str = ""
    fresh: str = ""      # `agm plan` in a fresh process: status and wall-clock seconds
    original: str = ""   # what the original answered (tests/conformance/original.json)


ORIGINAL = ROOT / "tests" / "conformance" / "original.json"


def original_results() -> dict[str, dict]:
    """The original AGGLPlanner's answers on the corpus, recorded by tools/oracle.py."""
    if not ORIGINAL.exists():
        return {}
    return {c["case"]: c["original"] for c in json.loads(ORIGINAL.read_text())["corpus"]}


def case_key(case: Case) -> str:
    """The oracle's name of a case: the grammar, then world and mission relative to its folder."""
    g = Path(case.grammar)
    return " ".join([case.grammar] + [os.path.relpath(p, g.parent) for p in (case.world, case.mission)])


def fresh_process(corpus: Path, case: Case, time_limit: float) -> tuple[str, float]:
    """What a user's first `agm plan` costs: a new process, nothing cached (wall clock)."""
    files = (str(corpus / p) for p in (case.grammar, case.world, case.mission))
    cmd = [sys.executable, "-m", "agm.cli", "plan", *files, "--json", "--time-limit", str(time_limit)]
    if case.include:
        cmd += ["-I", str(corpus / case.include)]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    secs = time.perf_counter() - t0
    try:
        return json.loads(p.stdout)["status"], secs
    except (ValueError, KeyError):
        return f"exit {p.returncode}", secs


def describe_original(o: dict | None, row: Row) -> str:
    if o is None:
        return ""
    if o["outcome"] != "solved":
        text = {"unsolvable": f"unsolvable (within +{o.get('bound')} symbols)",
                "timeout": "no plan in 150 s", "error": "error: " + (o.get("message") or "")[:60]}
        out = text.get(o["outcome"], o["outcome"])
    else:
        out = f"{o['length']} steps, cost {min(o['cost'], o['rules_cost']):g}"
    return out + (f", {o['seconds']:.1f} s" if o.get("seconds") is not None else "")


def run_case(corpus: Path, case: Case, time_limit: float, mode: str = "optimal", fallback: bool = True) -> Row:
    inc = [str(corpus / case.include)] if case.include else []
    try:
        g = load_grammar(corpus / case.grammar, inc)
    except GrammarError as e:
        return Row(case, "-", "refused", note=str(e).split(": ", 1)[-1])
    try:
        w = load_world(corpus / case.world)
        m = load_mission(corpus / case.mission)
        align_types(g, w, m)
        check_constants(w, m)
    except Exception as e:  # noqa: BLE001 - the table reports any input error
        return Row(case, len(g.rules), "bad input", note=str(e))
    res = plan(g, w, m, mode=mode, time_limit=time_limit)
    status, note = res.status.value, res.message if not res.solved else ""
    if res.status.value == "timeout" and mode == "optimal" and fallback:
        # Optimality out of reach in the time limit: say so, and show the fast mode's plan.
        res = plan(g, w, m, mode="fast", time_limit=time_limit)
        status = f"{res.status.value} (fast)"
        note = f"optimal mode reached the {time_limit:g} s limit" + ("" if res.solved else f"; {res.message}")
    if not res.solved and fallback and not any(getattr(r, "hierarchical", False) for r in g.rules.values()):
        # Last resort: Fast Downward on the project's PDDL export (same semantics; no hierarchy there).
        from agm.fastdownward import solve
        fd = solve(g, w, m, mode="optimal", time_limit=time_limit)
        if fd.solved:
            res, status = fd, "solved (Fast Downward)"
            note += "; the native fast mode too, so Fast Downward's optimal plan is shown"
    row = Row(case, len(g.rules), status, len(res.steps) if res.solved else None,
              res.cost if res.solved else None, res.seconds, note=note)
    if case.plan:
        row.reference = replay_reference(corpus, case, g, w, m)
    return row


def replay_reference(corpus: Path, case: Case, g, w, m) -> str:
    """Replay the original's .plan with our engine: does it apply and reach the mission?"""
    steps = load_plan(corpus / case.plan)
    engine = Engine(g)
    st = State.from_model(w)
    cost = 0.0
    for i, s in enumerate(steps, 1):
        if s.rule not in g.rules:
            return f"{len(steps)} steps; step {i} uses unknown rule {s.rule}"
        try:
            st = engine.apply_step(st, s)
        except ValueError as e:
            return f"{len(steps)} steps; step {i} ({s.rule}) does not apply: {e}"
        cost += g.rules[s.rule].plan_cost
    ok = Goal(g, m, State.from_model(w))(st)
    return f"{len(steps)} steps, cost {cost:g}, " + ("reaches the mission" if ok else "does not reach the mission")


PREAMBLE = """# The original AGM corpus

Every grammar, world, mission and plan of the original AGM software
(`../shared/agm-corpus`, see its README), run by `make corpus`
(`tools/corpus.py`; the test suite checks the refusals and a quick subset).

- *status*: `solved` (native planner, optimal mode), `solved (fast)` when the optimal search reached the
  time limit ({limit:g} s) and the fast mode's plan is shown instead, `solved (Fast Downward)` when both
  native modes reached it and Fast Downward on the project's PDDL export solved it, `unsolvable`
  (proven), `refused` (the grammar does not load: the note says why, with the file and line in the real
  message).
- *original .plan*: the original's reference plan replayed with this engine: does every step apply, what
  it costs, and whether it reaches the mission.
- Refusals are real errors in those files: a combo rule binding a variable its rule lacks, a combo naming
  a rule that does not exist, a rule body with a combo inside it, an include of a file that is not in the
  corpus (`examples/egg` loads with `-I examples/workingCopy/egg`, where `general.aggl` is).
- `clean_table_hard`: the reference plan uses `setTableClean`, a rule only the `_combo` variant of the
  grammar has, and without it the mission is unreachable.
- Hierarchical grammars (`egg/grammar.aggl`, `hri/domain.aggl`, `makeMeCoffee/domain.aggl`) are planned
  with their hierarchical rules; as in the original, a first hierarchical step is decomposed into
  concrete rules and later ones stay abstract (the *plan length* counts both).
- *time*: the planner in this process (the grammar's relaxed task may be cached from an earlier row);
  *fresh `agm plan`*: what a user's first request costs, `agm plan --json` in a new process, start-up
  included.
- *original*: what the original AGGLPlanner answered (`tools/oracle.py`, recorded in
  `tests/conformance/original.json`, 150 s a case; checkouts 56126a2 for untyped grammars, 9df0163 for
  typed ones with XML targets): its plan's length and cost, or `unsolvable` within its world-growth bound,
  or no plan within the 150 s. It returns its best plan 5 s after finding the first, so its plans are not
  always optimal, and its seconds include that wait. `examples/basic` is the one case where the project's
  plan costs more: the original never tests an LHS link from a symbol to itself (docs/semantics.md).

Times are wall-clock seconds on the 2-core development machine.

"""


def markdown(rows: list[Row], limit: float) -> str:
    out = [PREAMBLE.format(limit=limit),
           "| grammar | rules | world | mission | status | plan length | cost | time (s) | fresh `agm plan` (s) "
           "| original | original .plan | note |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    solved = [r for r in rows if "steps, cost" in r.original]
    if solved:
        secs = sorted(float(r.fresh.rsplit(", ", 1)[1]) for r in solved if r.fresh)
        under = sum(t < 1.0 for t in secs)
        out.insert(1, f"The original solves {len(solved)} of these missions; the project solves all "
                      f"{sum(r.status.startswith('solved') for r in solved)} of them, in a fresh process "
                      f"{under} under 1 s (median {secs[len(secs) // 2]:.2f} s, slowest {secs[-1]:.2f} s).\n")
    for r in rows:
        c = r.case
        out.append(f"| `{c.grammar}` | {r.rules} | `{Path(c.world).name}` | `{Path(c.mission).name}` | {r.status} | "
                   f"{'' if r.length is None else r.length} | {'' if r.cost is None else f'{r.cost:g}'} | "
                   f"{'' if r.seconds is None else f'{r.seconds:.3f}'} | {r.fresh} | {r.original} | "
                   f"{r.reference} | {r.note} |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--corpus", default=os.environ.get("AGM_CORPUS", str(DEFAULT_CORPUS)))
    ap.add_argument("--time-limit", type=float, default=20.0)
    ap.add_argument("--mode", choices=["optimal", "fast"], default="optimal")
    ap.add_argument("--markdown", help="write the table to this file")
    args = ap.parse_args(argv)
    corpus = Path(args.corpus)
    rows = []
    grammars_seen = set()
    originals = original_results()
    for case in CASES:
        grammars_seen.add(case.grammar)
        t0 = time.perf_counter()
        row = run_case(corpus, case, args.time_limit, args.mode)
        if row.status not in ("refused", "bad input"):
            status, secs = fresh_process(corpus, case, args.time_limit)
            row.fresh = f"{status}, {secs:.2f}"
        row.original = describe_original(originals.get(case_key(case)), row)
        rows.append(row)
        print(f"{row.status:10} {time.perf_counter() - t0:7.3f}s {case.grammar} {Path(case.mission).name} "
              f"{row.length} {row.cost} {row.reference} {row.note[:100]}", flush=True)
    # Grammars with no mission of their own: just load them.
    for gpath in sorted(p.relative_to(corpus).as_posix() for p in corpus.rglob("*.aggl")):
        if gpath in grammars_seen:
            continue
        try:
            g = load_grammar(corpus / gpath)
            rows.append(Row(Case(gpath, "-", "-"), len(g.rules), "loads", note="no mission in the corpus"))
        except GrammarError as e:
            rows.append(Row(Case(gpath, "-", "-"), "-", "refused", note=str(e).split(": ", 1)[-1]))
    if args.markdown:
        Path(args.markdown).write_text(markdown(rows, args.time_limit))
    return 0


if __name__ == "__main__":
    sys.exit(main())
