"""Differential oracle: the ORIGINAL AGM planner (AGGLPlanner, Python 2.7) beside this project's.

    .venv/bin/python tools/oracle.py GRAMMAR WORLD MISSION [GRAMMAR WORLD MISSION ...] [options]
    .venv/bin/python tools/oracle.py --corpus-cases [--only TEXT]   # the cases of tools/corpus.py
    .venv/bin/python tools/oracle.py --corpus-cases --record FILE   # the original's results as data
    .venv/bin/python tools/oracle.py --check FILE                   # re-run the original against FILE
    .venv/bin/python tools/oracle.py --setup [--source URL]         # clone the originals, smoke-test

Prints one JSON object per case: {"case", "original": {...}, "project": {...}, "agree", "why"}.
"original" has outcome (solved | unsolvable | timeout | error), plan ([{rule, params, hierarchical,
decomposed}]; `decomposed` marks the original's `#!` line for a hierarchical action already expanded
into the steps before it), length (steps without those), cost (the original's own: its search
node's cost, which honours `success`), rules_cost (the sum of the plan's rule costs), explored
(nodes it generated), end (its stop reason), bound (its world-growth limit), seconds, checkout.
"project" is `agm plan --json --mode optimal` run as a fresh process, with outcome (solved |
unsolvable | bound | timeout | error) and length added.  agree: the same solvability and, where the
original solved, a project cost <= the original's; null when either side gave no verdict.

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
decompose hierarchical actions (same function): hence 9df0163 for typed grammars with XML targets.
What fails is reported as an error, as it is.  Inputs are the original's, with two adaptations:
an include(...) of an absolute path of its authors' machines is linked to the file of that name
beside the grammar (as the project resolves it; listed under "staged"), and --align-types respells
world and target types as the grammar does (the original compares them case-sensitively).
--same-bound runs the project with the original's growth bound; --cross replays, on a
disagreement, each side's plan with the other's engine.

The original's results depend on time: it returns the best plan it has once 5 s have passed, and
searches that do not finish are cut at --timeout.  Record and check on an idle machine (--jobs 1);
--check reports every case whose outcome, plan length or cost moved, and the explored counts.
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


def original_bound(original_dir) -> int | None:
    """The original's maxWorldIncrement: its search keeps worlds within start + this many symbols."""
    source = Path(original_dir, "AGGLPlanner", "agglplanner.py").read_text()
    m = re.search(r"^maxWorldIncrement\s*=\s*(\d+)", source, re.M)
    return int(m.group(1)) if m else None


def _rel(path) -> str:
    """path relative to the corpus, if it is in it."""
    p = Path(path).resolve()
    return p.relative_to(CORPUS.resolve()).as_posix() if p.is_relative_to(CORPUS.resolve()) else str(p)


def _stage_includes(grammar: Path, include, wd: Path, staged: dict, seen=None) -> None:
    """The original looks for include(F) at '/'+F, './'+F and AGGLPATH/F.  An absolute F of its authors'
    machines (/home/robocomp/...) that is not here is linked, under the run's directory ('.'), to the
    file of that name beside the grammar or in an include directory, as the project resolves it."""
    seen = seen if seen is not None else {grammar.resolve()}
    for target in re.findall(r"^\s*include\s*\(\s*([^)]+?)\s*\)", grammar.read_text(errors="replace"), re.M):
        found = next((d / Path(target).name for d in [grammar.parent, *map(Path, include)]
                      if (d / Path(target).name).is_file()), None)
        if os.path.isabs(target) and not Path(target).exists() and found and target not in staged:
            link = wd / target.lstrip("/")
            link.parent.mkdir(parents=True, exist_ok=True)
            link.symlink_to(found)
            staged[target] = _rel(found)
        if found and found.resolve() not in seen:
            seen.add(found.resolve())
            _stage_includes(found, include, wd, staged, seen)


def _align_types(grammar: Path, path: str, wd: Path, staged: dict) -> str:
    """A copy of the XML file with each type="T" spelled as the grammar spells it (ignoring case)."""
    if not path.lower().endswith(".xml"):
        return path
    text = grammar.read_text(errors="replace")
    types = re.search(r"^\s*types\s*\{(.*?)\}", text, re.M | re.S)
    names = re.findall(r"\b\w+:(\w+)\(", text) + re.findall(r"\w+", types.group(1) if types else "")
    spelled = {t.lower(): t for t in names}
    text = Path(path).read_text(errors="replace")
    new = re.sub(r'\btype="([^"]*)"', lambda m: f'type="{spelled.get(m.group(1).lower(), m.group(1))}"', text)
    if new == text:
        return path
    out = wd / ("aligned-" + Path(path).name)
    out.write_text(new)
    staged[_rel(path)] = "types respelled as in the grammar"
    return str(out)


def run_original(original_dir, grammar, world, mission, timeout=30.0, include=(), python=PY2, replay=None,
                 align_types=False) -> dict:
    """Plan one case with the original AGGLPlanner (a fresh Python 2.7 process).  With replay (a list
    of {"rule", "params"}) plan nothing: apply those steps with the original's rule code instead.
    align_types: give it world and XML target with types spelled as the grammar spells them (the
    original compares types case-sensitively; the project does not)."""
    grammar, world, mission = (str(Path(p).resolve()) for p in (grammar, world, mission))
    include = [str(Path(i).resolve()) for i in include]
    env = dict(os.environ, AGGLPATH=";".join([str(Path(grammar).parent)] + include))
    t0 = time.perf_counter()
    staged: dict = {}
    with tempfile.TemporaryDirectory(prefix="agm-oracle-") as wd:
        _stage_includes(Path(grammar), include, Path(wd), staged)
        if align_types:
            world, mission = (_align_types(Path(grammar), p, Path(wd), staged) for p in (world, mission))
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
    res["bound"] = original_bound(original_dir)
    if staged:
        res["staged"] = staged
    return res


def run_project(grammar, world, mission, timeout=30.0, include=(), mode="optimal", agm=None,
                max_new_symbols=None) -> dict:
    """Plan one case with this project's `agm plan --json` (a fresh process)."""
    agm = agm or str(ROOT / ".venv" / "bin" / "agm")
    cmd = [agm, "plan", str(grammar), str(world), str(mission), "--json", "--mode", mode,
           "--time-limit", str(timeout)] + [a for i in include for a in ("-I", str(i))]
    if max_new_symbols is not None:
        cmd += ["--max-new-symbols", str(max_new_symbols)]
    t0 = time.perf_counter()
    rc, out, err, killed = _run(cmd, timeout + GRACE)
    try:
        res = json.loads(out)
    except ValueError:
        res = {"status": "killed" if killed else "error", "plan": None, "cost": None,
               "seconds": time.perf_counter() - t0, "message": err.strip()[-800:]}
    status = res.get("status")
    res["exit"] = rc
    res["outcome"] = status if status in ("solved", "unsolvable", "timeout") else "bound" if status == "bound reached" \
        else "timeout" if status in ("cancelled", "killed") else "error"
    res["bound"] = max_new_symbols
    res["commit"] = _checkout(ROOT)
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


def cross_check(orig, grammar, world, mission, a, b, timeout=30.0, include=(), align_types=False) -> dict:
    """Each side's plan replayed by the other side's engine."""
    out = {}
    if b.get("outcome") == "solved":
        r = run_original(orig, grammar, world, mission, timeout, include, replay=b["plan"], align_types=align_types)
        out["project_plan_in_original"] = r.get("replay") or r.get("message")
    if a.get("outcome") == "solved":
        steps = [s for s in a["plan"] if not s["decomposed"]]
        out["original_plan_in_project"] = replay_in_project(grammar, world, mission, steps, include)
    return out


def compare(a: dict, b: dict):
    """(agree, why) for the original's result a and the project's b; agree is None without two verdicts.
    The original's 'unsolvable' means no plan within its growth bound (a['bound'] symbols)."""
    oa, ob = a["outcome"], b["outcome"]
    for side, o, r in (("original", oa, a), ("project", ob, b)):
        if o in ("error", "timeout") and not (side == "project" and oa == "solved"):
            return None, f"no verdict: {side} {o}" + (f" ({r.get('message', '')[:200]})" if r.get("message") else "")
    same = b.get("bound") is not None and b.get("bound") == a.get("bound")
    if oa == "solved" and ob != "solved":
        return False, f"the original solved it (length {a['length']}, cost {a['cost']:g}); the project: {ob}"
    if oa == "unsolvable" and ob == "solved":
        return False, (f"the project solved it (length {b['length']}, cost {b['cost']:g}); the original exhausted "
                       f"its search ({a.get('explored')} nodes), worlds within +{a.get('bound')} symbols"
                       + (", the project's bound too" if same else " (--same-bound gives the project that bound)"))
    if oa == "unsolvable" and ob == "bound":
        if same:
            return True, f"neither has a plan within +{a['bound']} symbols"
        return None, f"no verdict: the project reached its bound, the original exhausted +{a.get('bound')} symbols"
    if oa == "unsolvable":
        return True, "both unsolvable" + ("" if same else f" (the original within +{a.get('bound')} symbols)")
    if any(s.get("hierarchical") for s in a["plan"] + b["plan"]):
        # Only the first hierarchical action is decomposed (by the original; the project does the same):
        # such plans are partly abstract, and which part is abstract may differ.
        return True, (f"both solved; costs not compared, the plans are partly abstract (the original's: search cost "
                      f"{a['cost']:g}, rule costs {a['rules_cost']:g}; the project's cost {b['cost']:g})")
    ref = min(a["cost"], a["rules_cost"])  # the original may drop leading steps after its search
    if b["cost"] <= ref + EPS:
        return True, f"both solved; cost {b['cost']:g} (project) <= {ref:g} (original)"
    return False, f"both solved, but the project's cost {b['cost']:g} > the original's {ref:g}"


def case_name(grammar, world, mission) -> str:
    g = Path(grammar).resolve()
    try:
        gname = g.relative_to(CORPUS.resolve()).as_posix()
    except ValueError:
        gname = str(grammar)
    return " ".join([gname] + [os.path.relpath(Path(p).resolve(), g.parent) for p in (world, mission)])


def run_case(grammar, world, mission, args, include=()) -> dict:
    orig = choose_original(grammar, mission, args.original, args.original_untyped, args.original_xml)
    a = run_original(orig, grammar, world, mission, args.timeout, include, align_types=args.align_types)
    out = {"case": case_name(grammar, world, mission), "original": a}
    if not args.original_only:
        b = run_project(grammar, world, mission, args.timeout, include,
                        max_new_symbols=a["bound"] if args.same_bound else None)
        out["project"] = b
        out["agree"], out["why"] = compare(a, b)
        if args.cross and out["agree"] is False:
            out["cross"] = cross_check(orig, grammar, world, mission, a, b, args.timeout, include, args.align_types)
    return out


def corpus_cases(corpus: Path, only=None):
    """(grammar, world, mission, include) of tools/corpus.py's manifest."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from corpus import CASES
    for c in CASES:
        t = (str(corpus / c.grammar), str(corpus / c.world), str(corpus / c.mission),
             (str(corpus / c.include),) if c.include else ())
        if only is None or any(o in " ".join(t[:3]) for o in only):
            yield t


RECORDED = ("outcome", "length", "cost", "rules_cost", "explored", "end", "bound", "plan", "checkout", "staged",
            "message")


def record(results, path, args):
    data = {"tool": "tools/oracle.py", "timeout": args.timeout, "align_types": args.align_types,
            "corpus_relative": True, "cases": [
        {"grammar": g, "world": w, "mission": m, "include": list(i), "case": r["case"], "timeout": args.timeout,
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
    args.original_only, args.align_types = True, data.get("align_types", False)
    bad = 0
    for c in data["cases"]:
        args.timeout = c.get("timeout", data["timeout"])
        r = run_case(*(str(CORPUS / c[k]) for k in ("grammar", "world", "mission")), args,
                     tuple(str(CORPUS / i) for i in c["include"]))
        want, got = c["original"], r["original"]
        diff = [k for k in ("outcome", "length", "cost") if want[k] != got[k]]
        print(json.dumps({"case": c["case"], "reproduced": not diff, "differs": {k: [want[k], got[k]] for k in diff},
                          "explored": [want["explored"], got.get("explored")], "seconds": round(got["seconds"], 3)}),
              flush=True)
        bad += bool(diff)
    print(f"{len(data['cases']) - bad} of {len(data['cases'])} recorded results reproduced", file=sys.stderr)
    return 1 if bad else 0


# -- the conformance suite: tests/conformance/original.json --------------------------------------
CONFORMANCE = ROOT / "tests" / "conformance"


def conformance_cases(seed: int, count: int, workdir: Path, corpus: bool = True):
    """(section, name, grammar, world, mission, include) of the suite: every construct case, the
    generator's cases for (seed, count) written under workdir, and the corpus (tools/corpus.py)."""
    for d in sorted(p for p in (CONFORMANCE / "constructs").iterdir() if (p / "grammar.aggl").exists()):
        yield "constructs", f"constructs/{d.name}", d / "grammar.aggl", d / "world.xml", d / "mission.aggt", ()
    subprocess.run([sys.executable, str(ROOT / "tools" / "conformance_gen.py"), "--seed", str(seed),
                    "--count", str(count), "--out", str(workdir)], check=True, capture_output=True)
    for d in sorted(workdir.glob("case-*")):
        yield "random", d.name, d / "grammar.aggl", d / "world.xml", d / "mission.aggt", ()
    if corpus:
        for g, w, m, inc in corpus_cases(CORPUS):
            yield "corpus", case_name(g, w, m), Path(g), Path(w), Path(m), inc


def _entry(section, name, g, w, m, inc, original, timeout) -> dict:
    e = {"case": name, "timeout": timeout, "original": {k: original.get(k) for k in RECORDED}
         | {"seconds": round(original["seconds"], 3)}}
    if section == "corpus":
        e |= {k: os.path.relpath(p, CORPUS) for k, p in (("grammar", g), ("world", w), ("mission", m))}
        e["include"] = [os.path.relpath(i, CORPUS) for i in inc]
    return e


def record_conformance(path, args, seed: int, count: int) -> None:
    """Run the original on the whole suite and write tests/conformance/original.json."""
    data = {"tool": "tools/oracle.py --conformance", "timeout": args.timeout, "align_types": args.align_types,
            "checkouts": COMMITS, "constructs": [], "random": {"seed": seed, "count": count, "cases": []},
            "corpus": []}
    reuse = json.loads(Path(args.corpus_from).read_text())["cases"] if args.corpus_from else None
    if reuse is not None:
        data["corpus"] = [{"case": c["case"], "timeout": c.get("timeout"), "original": c["original"],
                           **{k: c[k] for k in ("grammar", "world", "mission", "include")}} for c in reuse]
    with tempfile.TemporaryDirectory(prefix="agm-conformance-") as wd:
        cases = list(conformance_cases(seed, count, Path(wd), corpus=reuse is None))
        args.original_only = True
        with ThreadPoolExecutor(max(1, args.jobs)) as ex:
            results = ex.map(lambda c: run_case(*c[2:5], args, c[5]), cases)
            for c, r in zip(cases, results):
                print(json.dumps({"section": c[0], "case": c[1], "outcome": r["original"]["outcome"],
                                  "cost": r["original"]["cost"]}), flush=True)
                entry = _entry(*c, r["original"], args.timeout)
                (data["random"]["cases"] if c[0] == "random" else data[c[0]]).append(entry)
    Path(path).write_text(json.dumps(data, indent=1) + "\n")


def check_conformance(path, args) -> int:
    """Re-run the original on every case of the suite's record: same outcome, length and cost?"""
    data = json.loads(Path(path).read_text())
    args.original_only, args.align_types = True, data.get("align_types", False)
    args.timeout = data["timeout"]
    bad = total = 0
    with tempfile.TemporaryDirectory(prefix="agm-conformance-") as wd:
        spec = data["random"]
        recorded = {("constructs", e["case"]): e for e in data["constructs"]}
        recorded |= {("random", e["case"]): e for e in spec["cases"]}
        recorded |= {("corpus", e["case"]): e for e in data["corpus"]}
        cases = list(conformance_cases(spec["seed"], spec["count"], Path(wd), corpus=not args.skip_corpus))
        for c in [c for c in cases if c[:2] not in recorded]:
            print(json.dumps({"case": c[1], "reproduced": False, "why": "not recorded"}), flush=True)
            bad += 1
        cases = [c for c in cases if c[:2] in recorded]

        def rerun(c):
            a = argparse.Namespace(**vars(args))
            a.timeout = recorded[c[:2]].get("timeout") or data["timeout"]
            return run_case(*c[2:5], a, c[5])["original"]

        with ThreadPoolExecutor(max(1, args.jobs)) as ex:
            for c, got in zip(cases, ex.map(rerun, cases)):
                want = recorded[c[:2]]
                diff = {k: [want["original"][k], got.get(k)] for k in ("outcome", "length", "cost")
                        if want["original"][k] != got.get(k)}
                total += 1
                bad += bool(diff)
                print(json.dumps({"case": c[1], "reproduced": not diff, "differs": diff,
                                  "explored": [want["original"]["explored"], got.get("explored")]}), flush=True)
    print(f"{total - bad} of {total} recorded results reproduced", file=sys.stderr)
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
    r = run_original(args.original_untyped or args.original, b / "grammar.aggl", b / "initialModel.xml",
                     b / "targetModel.aggt", 30)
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
    ap.add_argument("--same-bound", action="store_true",
                    help="run the project with the original's world-growth bound (--max-new-symbols)")
    ap.add_argument("--align-types", action="store_true",
                    help="give the original world and XML target with types spelled as in the grammar")
    ap.add_argument("--cross", action="store_true",
                    help="on disagreement, replay each side's plan with the other's engine")
    ap.add_argument("--original-only", action="store_true", help="do not run the project")
    ap.add_argument("--record", metavar="FILE", help="write the original's results as JSON data")
    ap.add_argument("--check", metavar="FILE", help="re-run the original and compare with FILE")
    ap.add_argument("--conformance", action="store_true",
                    help="the whole suite (constructs, random cases, corpus): with --record FILE write "
                         "tests/conformance/original.json, with --check FILE re-run it")
    ap.add_argument("--corpus-from", metavar="FILE",
                    help="--conformance --record: take the corpus' results from this earlier record")
    ap.add_argument("--skip-corpus", action="store_true",
                    help="--check of the suite: leave the corpus out (its cases run up to 150 s each)")
    ap.add_argument("--seed", type=int, default=0, help="--conformance --record: the generator's seed")
    ap.add_argument("--count", type=int, default=600, help="--conformance --record: random cases")
    ap.add_argument("--setup", action="store_true", help="clone the originals and smoke-test them")
    ap.add_argument("--source", default=SOURCE, help="git URL to clone the original from (--setup)")
    args = ap.parse_args(argv)
    args.original_untyped, args.original_xml = args.original_untyped or None, args.original_xml or None
    CORPUS = Path(args.corpus)
    if args.setup:
        return setup(args)
    if args.conformance and args.record:
        record_conformance(args.record, args, args.seed, args.count)
        return 0
    if args.check:
        if "constructs" in json.loads(Path(args.check).read_text()):
            return check_conformance(args.check, args)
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
        record(results, args.record, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
