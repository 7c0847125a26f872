"""Differential oracle: the ORIGINAL AGM planner (AGGLPlanner, Python 2.7) beside this project's.

    python tools/oracle.py GRAMMAR WORLD MISSION [GRAMMAR WORLD MISSION ...] [options]
    python tools/oracle.py --corpus-cases [--only TEXT]     # the cases of tools/corpus.py
    python tools/oracle.py --corpus-cases --record FILE     # write the original's results as data
    python tools/oracle.py --check FILE                     # re-run the original, compare with FILE
    python tools/oracle.py --setup                          # fetch the two originals, smoke-test them

Prints one JSON object per case: {"case", "original": {...}, "project": {...}, "agree", "why"}.
"original" has outcome (solved | unsolvable | timeout | error), plan ([{rule, params, hierarchical,
decomposed}]), length, cost (the original's own: its search node's cost, which honours `success`),
rules_cost (the sum of the plan's rule costs), explored (nodes it generated), end (its stop
reason), seconds, checkout.  "project" is `agm plan --json --mode optimal` run as a fresh process,
with outcome and length added.  agree: the same solvability and, where the original solved, a
project cost <= the original's; null when either side gave no verdict (timeout, error).

Python API (tools/ is not a package: sys.path.insert(0, "tools"); import oracle):
run_original(original_dir, grammar, world, mission, timeout=30), run_project(grammar, world,
mission, timeout=30), compare(original, project) -> (agree, why), choose_original(grammar,
mission, typed, untyped, xml), cross_check(...), replay_in_project(...).

Setting up the original (nothing of it is copied into this repository; it is run where it lies):
- Python 2.7 (pyenv: `pyenv install 2.7.18`; the interpreter is $AGM_ORACLE_PYTHON, default
  ~/.pyenv/versions/2.7.18/bin/python).  No packages are needed: the original ships its own
  pyparsing (python/pyparsinglocal.py), and xmllib is in 2.7's standard library.
- Checkouts of github.com/ljmanso/AGM (`--setup` clones them; `--source` picks the clone URL):
  fbfc41a (2020, typed AGGL: grammars with a `types {}` section) for --original; 56126a2 (2017-03,
  the last whose parser reads untyped grammars) for --original-untyped; 9df0163 (2017-08, the last
  that reads types and still plans XML targets) for --original-xml.  The grammar's text and the
  mission's extension pick one.  Defaults: $AGM_ORIGINAL, $AGM_ORIGINAL_UNTYPED, $AGM_ORIGINAL_XML,
  else ../agm-orig/<commit> beside this repository.
- tools/oracle_driver_py2.py does what the original's AGGLPlanner/agglplan.py does, but writes the
  generated domain and target code into a private temporary directory (the original hard-codes
  /tmp/domain.py), so cases run in parallel safely (--jobs).

The original's planner, as run (its defaults, unchanged): best-first search on cost - 10*score,
worlds grown by at most 5 symbols (6 in 56126a2), it stops 5 s after its first plan (so its plans
are not always optimal), or when the open list is empty ("unsolvable" is therefore bounded by that
growth limit).  --timeout stops its search (its own stop flag), and kills it 15 s later.
fbfc41a cannot plan XML targets (its generateTarget is gone; it says "use AGGT files"), nor
decompose hierarchical actions (same function), hence 9df0163 for those; what fails is reported as an
error, as it is.  --cross replays, on a disagreement, each side's plan with the other's engine.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DRIVER = Path(__file__).resolve().with_name("oracle_driver_py2.py")
PY2 = os.environ.get("AGM_ORACLE_PYTHON", str(Path.home() / ".pyenv/versions/2.7.18/bin/python"))
ORIGINAL = os.environ.get("AGM_ORIGINAL", str(ROOT.parent / "agm-orig" / "fbfc41a"))
ORIGINAL_UNTYPED = os.environ.get("AGM_ORIGINAL_UNTYPED", str(ROOT.parent / "agm-orig" / "56126a2"))
ORIGINAL_XML = os.environ.get("AGM_ORIGINAL_XML", str(ROOT.parent / "agm-orig" / "9df0163"))
CORPUS = Path(os.environ.get("AGM_CORPUS", str(ROOT.parent / "shared" / "agm-corpus")))
SOURCE = "https://github.com/ljmanso/AGM.git"
COMMITS = {"typed": "fbfc41a", "untyped": "56126a2", "xml": "9df0163"}
GRACE = 15.0  # seconds past the timeout before a process is killed
EPS = 1e-9


def is_typed(grammar) -> bool:
    """Does the grammar have a `types {}` section (after its `===` editor header)?"""
    text = Path(grammar).read_text(errors="replace")
    return re.search(r"^\s*types\s*(\{|$)", text.split("===", 1)[-1], re.M) is not None


def choose_original(grammar, mission, typed=ORIGINAL, untyped=None, xml=None) -> str:
    """The checkout for this case: `untyped` (if given) for grammars without types; `xml` (if given)
    for typed grammars with an XML target; else `typed`."""
    if untyped is not None and not is_typed(grammar):
        return untyped
    return xml if xml is not None and not str(mission).lower().endswith(".aggt") else typed


def _run(cmd, timeout, env=None):
    """Run cmd in its own process group; kill the group past timeout. (rc, stdout, stderr, killed)."""
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                         start_new_session=True)
    try:
        out, err = p.communicate(timeout=timeout)
        return p.returncode, out, err, False
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        out, err = p.communicate()
        return p.returncode, out, err, True


def _checkout(original_dir) -> str:
    r = subprocess.run(["git", "-C", str(original_dir), "rev-parse", "--short=7", "HEAD"],
                       capture_output=True, text=True)
    return r.stdout.strip() if r.returncode == 0 else Path(original_dir).name


def run_original(original_dir, grammar, world, mission, timeout=30.0, include=(), python=PY2, replay=None) -> dict:
    """Plan one case with the original AGGLPlanner (a fresh Python 2.7 process).  With replay (a list
    of {"rule", "params"}) plan nothing: apply those steps with the original's rule code instead."""
    grammar, world, mission = (str(Path(p).resolve()) for p in (grammar, world, mission))
    env = dict(os.environ, AGGLPATH=";".join([str(Path(grammar).parent)] + [str(Path(i).resolve()) for i in include]))
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="agm-oracle-") as wd:
        cmd = [python, str(DRIVER), str(original_dir), wd, grammar, world, mission, str(timeout)]
        if replay is not None:
            Path(wd, "replay.json").write_text(json.dumps(replay))
            cmd.append(str(Path(wd, "replay.json")))
        rc, out, err, killed = _run(cmd, timeout + GRACE, env)
        log = Path(wd, "original.log")
        log = log.read_text(errors="replace") if log.exists() else ""
    lines = out.strip().splitlines()
    try:
        res = json.loads(lines[-1])
    except (IndexError, ValueError):
        res = {"outcome": "timeout" if killed else "error", "plan": None, "cost": None,
               "message": (f"killed after {timeout + GRACE:g} s" if killed else f"driver exit {rc}")
               + (": " + (err + log).strip()[-800:] if not killed else "")}
        res["seconds"] = time.perf_counter() - t0
    if res["outcome"] == "error" and log:
        res["log_tail"] = log.strip()[-800:]
    res["length"] = None if res.get("plan") is None else sum(not s["decomposed"] for s in res["plan"])
    res["checkout"] = _checkout(original_dir)
    return res


def run_project(grammar, world, mission, timeout=30.0, include=(), mode="optimal", agm=None) -> dict:
    """Plan one case with this project's `agm plan --json` (a fresh process)."""
    agm = agm or str(ROOT / ".venv" / "bin" / "agm")
    cmd = [agm, "plan", str(grammar), str(world), str(mission), "--json", "--mode", mode,
           "--time-limit", str(timeout)] + [a for i in include for a in ("-I", str(i))]
    t0 = time.perf_counter()
    rc, out, err, killed = _run(cmd, timeout + GRACE)
    try:
        res = json.loads(out)
    except ValueError:
        res = {"status": "killed" if killed else "error", "plan": None, "cost": None,
               "seconds": time.perf_counter() - t0, "message": err.strip()[-800:]}
    status = res.get("status")
    res["exit"] = rc
    res["outcome"] = status if status in ("solved", "unsolvable", "timeout") else \
        "timeout" if status in ("cancelled", "killed") else "error"
    res["length"] = None if res.get("plan") is None or res["outcome"] != "solved" else len(res["plan"])
    for s in res.get("plan") or []:
        s["params"] = {k: str(v) for k, v in s["params"].items()}
    return res


def replay_in_project(grammar, world, mission, steps, include=()) -> str:
    """Apply steps (the original's plan) with this project's engine (tools/corpus.py's replay)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import corpus  # needs the project's venv
    from agm.aggl import load_grammar, load_mission
    from agm.problem import align_types
    from agm.worldio import load_world
    try:
        g = load_grammar(grammar, [str(i) for i in include])
        w, m = load_world(world), load_mission(mission)
        align_types(g, w, m)
    except Exception as e:  # noqa: BLE001 - any refusal is the answer
        return f"does not load: {e}"
    with tempfile.NamedTemporaryFile("w", suffix=".plan") as f:
        f.write("".join(f"{s['rule']}@{s['params']!r}\n" for s in steps))
        f.flush()
        return corpus.replay_reference(Path("/"), corpus.Case(str(grammar), str(world), str(mission), f.name), g, w, m)


def cross_check(orig, grammar, world, mission, a, b, timeout=30.0, include=()) -> dict:
    """Each side's plan replayed by the other side's engine."""
    out = {}
    if b.get("outcome") == "solved":
        r = run_original(orig, grammar, world, mission, timeout, include, replay=b["plan"])
        out["project_plan_in_original"] = r.get("replay") or r.get("message")
    if a.get("outcome") == "solved":
        steps = [s for s in a["plan"] if not s["decomposed"]]
        out["original_plan_in_project"] = replay_in_project(grammar, world, mission, steps, include)
    return out


def compare(a: dict, b: dict):
    """(agree, why) for the original's result a and the project's b; agree is None without two verdicts."""
    oa, ob = a["outcome"], b["outcome"]
    for side, o, r in (("original", oa, a), ("project", ob, b)):
        if o in ("error", "timeout") and not (side == "project" and oa == "solved"):
            return None, f"no verdict: {side} {o}" + (f" ({r.get('message', '')[:200]})" if r.get("message") else "")
    if oa == "solved" and ob != "solved":
        return False, f"the original solved it (length {a['length']}, cost {a['cost']:g}); the project: {ob}"
    if oa == "unsolvable" and ob == "solved":
        return False, (f"the project solved it (length {b['length']}, cost {b['cost']:g}); the original "
                       f"exhausted its bounded search ({a.get('explored')} nodes): {a.get('end')}")
    if oa == "unsolvable":
        return True, "both unsolvable"
    if any(s["hierarchical"] for s in a["plan"]):
        # The original decomposes only the first hierarchical action: its plan is partly abstract.
        return True, (f"both solved; costs not comparable: the original's plan is partly abstract (search cost "
                      f"{a['cost']:g}, rule costs {a['rules_cost']:g}), the project's cost {b['cost']:g}")
    if b["cost"] <= a["cost"] + EPS:
        return True, f"both solved; cost {b['cost']:g} (project) <= {a['cost']:g} (original)"
    return False, f"both solved, but the project's cost {b['cost']:g} > the original's {a['cost']:g}"


def case_name(grammar, world, mission) -> str:
    g = Path(grammar).resolve()
    try:
        gname = g.relative_to(CORPUS.resolve()).as_posix()
    except ValueError:
        gname = str(grammar)
    return " ".join([gname] + [os.path.relpath(Path(p).resolve(), g.parent) for p in (world, mission)])


def run_case(grammar, world, mission, args, include=()) -> dict:
    orig = choose_original(grammar, mission, args.original, args.original_untyped, args.original_xml)
    a = run_original(orig, grammar, world, mission, args.timeout, include)
    out = {"case": case_name(grammar, world, mission), "original": a}
    if not args.original_only:
        b = run_project(grammar, world, mission, args.timeout, include)
        out["project"] = b
        out["agree"], out["why"] = compare(a, b)
        if args.cross and out["agree"] is False:
            out["cross"] = cross_check(orig, grammar, world, mission, a, b, args.timeout, include)
    return out


def corpus_cases(corpus: Path, only=None):
    """(grammar, world, mission, include) of tools/corpus.py's manifest."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from corpus import CASES  # noqa: E402 - needs the project's venv (it imports agm)
    for c in CASES:
        t = (str(corpus / c.grammar), str(corpus / c.world), str(corpus / c.mission),
             (str(corpus / c.include),) if c.include else ())
        if only is None or any(o in " ".join(t[:3]) for o in only):
            yield t


RECORDED = ("outcome", "length", "cost", "rules_cost", "explored", "end", "plan", "checkout", "message")


def record(results, path, timeout):
    data = {"tool": "tools/oracle.py", "timeout": timeout, "corpus_relative": True, "cases": [
        {"grammar": g, "world": w, "mission": m, "include": list(i), "case": r["case"],
         "original": {k: r["original"].get(k) for k in RECORDED} | {"seconds": round(r["original"]["seconds"], 3)}}
        for (g, w, m, i), r in results]}
    for c in data["cases"]:
        for k in ("grammar", "world", "mission"):
            c[k] = os.path.relpath(c[k], CORPUS)
        c["include"] = [os.path.relpath(i, CORPUS) for i in c["include"]]
    Path(path).write_text(json.dumps(data, indent=1) + "\n")


def check(path, args) -> int:
    """Re-run the original on every recorded case: same outcome, plan length and cost?"""
    data = json.loads(Path(path).read_text())
    cases = [(str(CORPUS / c["grammar"]), str(CORPUS / c["world"]), str(CORPUS / c["mission"]),
              tuple(str(CORPUS / i) for i in c["include"])) for c in data["cases"]]
    args.original_only = True
    bad = 0
    for c, r in zip(data["cases"], run_all(cases, args)):
        want, got = c["original"], r["original"]
        diff = [k for k in ("outcome", "length", "cost") if want[k] != got[k]]
        print(json.dumps({"case": c["case"], "reproduced": not diff, "differs": {k: [want[k], got[k]] for k in diff},
                          "explored": [want["explored"], got.get("explored")], "seconds": round(got["seconds"], 3)}),
              flush=True)
        bad += bool(diff)
    print(f"{len(cases) - bad} of {len(cases)} recorded results reproduced", file=sys.stderr)
    return 1 if bad else 0


def run_all(cases, args):
    with ThreadPoolExecutor(max(1, args.jobs)) as ex:
        yield from ex.map(lambda t: run_case(*t[:3], args, t[3]), cases)


def setup(args) -> int:
    """Clone the three checkouts (if missing) and plan examples/basic with the untyped one."""
    for d, commit in ((args.original, COMMITS["typed"]), (args.original_untyped, COMMITS["untyped"]),
                      (args.original_xml, COMMITS["xml"])):
        if not d:
            continue
        if not Path(d).exists():
            subprocess.run(["git", "clone", "-q", args.source, d], check=True)
            subprocess.run(["git", "-C", d, "checkout", "-q", commit], check=True)
        print(f"{d}: {_checkout(d)}")
    subprocess.run([PY2, "--version"], check=True)
    b = CORPUS / "examples" / "basic"
    r = run_original(args.original_untyped, b / "grammar.aggl", b / "initialModel.xml", b / "targetModel.aggt", 30)
    print(json.dumps({k: r.get(k) for k in ("outcome", "length", "cost", "explored", "message")}))
    return 0 if r["outcome"] == "solved" else 1


def main(argv=None) -> int:
    global CORPUS
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="*", help="GRAMMAR WORLD MISSION, repeated")
    ap.add_argument("--original", default=ORIGINAL, help="checkout of the original (typed AGGL)")
    ap.add_argument("--original-untyped", default=ORIGINAL_UNTYPED,
                    help="checkout for grammars without types{} ('' to always use --original)")
    ap.add_argument("--original-xml", default=ORIGINAL_XML,
                    help="checkout for typed grammars with XML targets ('' to use --original)")
    ap.add_argument("--timeout", type=float, default=30.0, help="seconds per planner run")
    ap.add_argument("-I", "--include", action="append", default=[], help="include(...) directory")
    ap.add_argument("--corpus-cases", action="store_true", help="the cases of tools/corpus.py")
    ap.add_argument("--corpus", default=str(CORPUS))
    ap.add_argument("--only", action="append", help="with --corpus-cases: paths containing this text")
    ap.add_argument("--jobs", type=int, default=1, help="cases run in parallel (times get noisier)")
    ap.add_argument("--cross", action="store_true",
                    help="on disagreement, replay each side's plan with the other's engine")
    ap.add_argument("--original-only", action="store_true", help="do not run the project")
    ap.add_argument("--record", metavar="FILE", help="write the original's results as JSON data")
    ap.add_argument("--check", metavar="FILE", help="re-run the original and compare with FILE")
    ap.add_argument("--setup", action="store_true", help="clone the originals and smoke-test them")
    ap.add_argument("--source", default=SOURCE, help="git URL to clone the original from (--setup)")
    args = ap.parse_args(argv)
    args.original_untyped, args.original_xml = args.original_untyped or None, args.original_xml or None
    CORPUS = Path(args.corpus)
    if args.setup:
        return setup(args)
    if args.check:
        return check(args.check, args)
    if len(args.files) % 3:
        ap.error("cases are given as GRAMMAR WORLD MISSION triples")
    cases = [(*args.files[i:i + 3], tuple(args.include)) for i in range(0, len(args.files), 3)]
    if args.corpus_cases:
        cases += list(corpus_cases(CORPUS, args.only))
    if not cases:
        ap.error("no cases: give GRAMMAR WORLD MISSION or --corpus-cases")
    results = []
    for case, r in zip(cases, run_all(cases, args)):
        print(json.dumps(r), flush=True)
        results.append((case, r))
    if args.record:
        record(results, args.record, args.timeout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
