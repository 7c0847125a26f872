"""Benchmarks: what a planning request costs, native planner against Fast Downward in the same run.

    python benchmarks/run.py [--quick] [--families rooms,tables,...] [--time-limit S] [--markdown FILE]

Every number is a fresh process (``--one``, below), so nothing is cached from an earlier
request:

- ``first request``: ``plan()`` in a new process, after the grammar, world and mission are
  loaded (what ``agm plan`` or a freshly started planner service spends planning);
- ``new version``: in that process, ``plan()`` again on a new model version (one more symbol,
  so every per-model cache misses: what the planner service spends per accepted change);
- ``warm``: the same model again (labelled extra; caches hit);
- Fast Downward: ``solve()`` in a new process (the project's PDDL export, translate + search
  as processes), ``astar(lmcut())`` and ``lama-first``, given the pool the native plan needs
  (how often each creating rule fires in it), so no retry inflates its time.

Runs are interleaved per instance (native optimal, native fast, FD optimal, FD lama-first), and
the machine's load average is printed before and after.  A run under 5 s is repeated
(``--repeat``, 3 by default, still interleaved: each a new process) and the median shown, on
both sides alike: a shared machine's speed drifts by tens of percent from one second to the next.
Each family ends with a growth exponent: the slope of log(time) over log(size) across the sizes solved.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import scenarios
from tables import fmt_s, table

# -- one measurement, in a fresh process ------------------------------------------------------

def one(family: str, size: int, backend: str, mode: str, time_limit: float, pool: str | None) -> dict:
    t_load = time.perf_counter()
    g, w, m = scenarios.build(family, size)
    out: dict = {"symbols": len(w.symbols), "load_s": time.perf_counter() - t_load}
    if backend == "native":
        from agm.planner import plan
        c0, t0 = time.process_time(), time.perf_counter()
        res = plan(g, w, m, mode=mode, time_limit=time_limit)
        out.update(first_s=time.perf_counter() - t0, first_cpu_s=time.process_time() - c0)
        if res.solved and out["first_s"] < EXTRAS_UNDER:
            out.update(_extras(g, w, m, mode, time_limit))
        created = Counter(s.rule for s in res.steps if g.rules[s.rule].created) if res.solved else {}
        out["pool"] = dict(created)
    else:
        from agm.fastdownward import solve
        t0 = time.perf_counter()
        res = solve(g, w, m, mode=mode, time_limit=time_limit, pool=json.loads(pool) if pool else None)
        out["first_s"] = time.perf_counter() - t0
    out.update(status=str(res.status), steps=len(res.steps), cost=res.cost if res.solved else None)
    return out


EXTRAS_UNDER = 10.0   # seconds: slower first requests skip the new-version and warm runs


def _extras(g, w, m, mode: str, time_limit: float) -> dict:
    """The same process planning a new model version (one more symbol), then the same model again."""
    from agm.planner import plan
    out = {}
    newer = w.copy()
    newer.add_symbol(newer.next_id(), "obstacle" if "obstacle" in g.types.parents else "robot")
    newer.version += 1
    t0 = time.perf_counter()
    plan(g, newer, m, mode=mode, time_limit=time_limit)
    out["new_version_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    plan(g, w, m, mode=mode, time_limit=time_limit)
    out["warm_s"] = time.perf_counter() - t0
    return out


def fresh(family: str, size: int, backend: str, mode: str, time_limit: float, pool: dict | None = None) -> dict:
    cmd = [sys.executable, __file__, "--one", family, str(size), backend, mode, str(time_limit)]
    if pool:
        cmd.append(json.dumps(pool))
    t0 = time.perf_counter()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=3 * time_limit + 60)
    except subprocess.TimeoutExpired:
        return {"status": "killed", "process_s": time.perf_counter() - t0}
    if r.returncode != 0:
        return {"status": f"error: {r.stderr.strip().splitlines()[-1:]}", "process_s": time.perf_counter() - t0}
    d = json.loads(r.stdout.strip().splitlines()[-1])
    d["process_s"] = time.perf_counter() - t0
    return d


# -- the report ---------------------------------------------------------------------------------

def outcome(d: dict) -> str:
    return f"{d['steps']}/{d['cost']:g}" if d.get("cost") is not None else d["status"]


def ratio(fd: dict, native: dict) -> str:
    if native.get("cost") is None or fd.get("cost") is None:
        return "-"
    return f"{fd['first_s'] / native['first_s']:.2g}x"


def exponent(points: list[tuple[int, float]]) -> str:
    pts = [(math.log(n), math.log(t)) for n, t in points if t and t > 0]
    if len(pts) < 2:
        return "-"
    mx, my = sum(x for x, _ in pts) / len(pts), sum(y for _, y in pts) / len(pts)
    den = sum((x - mx) ** 2 for x, _ in pts)
    return f"{sum((x - mx) * (y - my) for x, y in pts) / den:.1f}" if den else "-"


KINDS = (("opt", "native", "optimal"), ("fast", "native", "fast"), ("fdopt", "fd", "optimal"), ("lama", "fd", "fast"))
REPEAT_UNDER = 5.0   # seconds: shorter runs are repeated (--repeat) and their median shown


def _short(ds: list[dict]) -> bool:
    return ds[-1].get("first_s") is not None and ds[-1]["first_s"] < REPEAT_UNDER


def _median(ds: list[dict]) -> dict:
    """The run of median time (an odd count; an even one takes the slower middle)."""
    timed = sorted((d for d in ds if d.get("first_s") is not None), key=lambda d: d["first_s"])
    return timed[len(timed) // 2] if timed else ds[0]


def planning(args) -> str:
    lines = []
    for family in args.families:
        sizes = scenarios.QUICK[family] if args.quick else scenarios.FAMILIES[family][0]
        rows, growth = [], {k: [] for k in ("opt", "fast", "fdopt", "lama")}
        for n in sizes:
            runs: dict[str, list[dict]] = {k: [] for k, _, _ in KINDS}
            for rep in range(args.repeat):
                # Interleaved, each a fresh process; a run over REPEAT_UNDER is not repeated.
                for k, backend, mode in KINDS:
                    if rep and not _short(runs[k]):
                        continue
                    # Fast Downward gets the pool the native plan needs (the native runs come first).
                    pool = (runs["opt"][0].get("pool") or runs["fast"][0].get("pool") or None) \
                        if backend == "fd" else None
                    runs[k].append(fresh(family, n, backend, mode, args.time_limit, pool))
            opt, fast, fdo, lama = (_median(runs[k]) for k, _, _ in KINDS)
            for k, d in (("opt", opt), ("fast", fast), ("fdopt", fdo), ("lama", lama)):
                if d.get("cost") is not None:
                    growth[k].append((n, d["first_s"]))
            rows.append([f"{family}-{n}", opt.get("symbols", "-"),
                         outcome(opt), fmt_s(opt.get("first_s")), fmt_s(opt.get("new_version_s")),
                         fmt_s(opt.get("warm_s")),
                         outcome(fast), fmt_s(fast.get("first_s")),
                         outcome(fdo), fmt_s(fdo.get("first_s")), ratio(fdo, opt),
                         outcome(lama), fmt_s(lama.get("first_s")), ratio(lama, fast)])
            print(f"  {family}-{n}: done", file=sys.stderr, flush=True)
        rows.append(["growth exponent", "", "", exponent(growth["opt"]), "", "", "", exponent(growth["fast"]),
                     "", exponent(growth["fdopt"]), "", "", exponent(growth["lama"]), ""])
        lines += [f"### {family}", "", table(
            ["instance", "symbols", "native optimal steps/cost", "first request", "new version", "warm (extra)",
             "native fast steps/cost", "first request", "FD lmcut steps/cost", "whole run", "FD ÷ native",
             "lama-first steps/cost", "whole run", "lama ÷ native fast"], rows), ""]
    return "\n".join(lines)


def verification(args) -> str:
    """One-step proposals on new model versions (CPU), and each family's whole plan as one proposal."""
    from agm.planner import plan
    from agm.rewrite import Engine
    from agm.state import State
    from agm.verify import Verifier

    rows = []
    for symbols in (200, 10000):
        g, w, m = scenarios.world_of(symbols)
        res = plan(g, w, m)
        eng = Engine(g)
        states = [State.from_model(w)]
        for s in res.steps:
            states.append(eng.apply_step(states[-1], s))
        # Two ways to hand over the current model, interleaved (one verifier each): as the
        # executive's head holds it, the State the last valid verdict returned (the model that
        # proposal made), and as a new WorldModel object, which the verifier then compares
        # with its last result (or converts).
        v_held, v_fresh = Verifier(g), Verifier(g)
        held, fresh, known = [], [], None
        for a, b in zip(states, states[1:]):
            for v, times in ((v_held, held), (v_fresh, fresh)):
                ma, mb = a.to_model(), b.to_model()   # new objects: nothing cached per model
                current = known if v is v_held and known is not None else ma
                c0 = time.process_time()
                r = v.verify(current, mb)
                times.append(time.process_time() - c0)
                assert r.valid
                if v is v_held:
                    known = r.state
        held.sort()
        fresh.sort()
        rows.append([len(w.symbols), fmt_s(held[len(held) // 2]), fmt_s(held[-1]), fmt_s(fresh[len(fresh) // 2]),
                     fmt_s(fresh[-1])])
    out = [table(["model symbols", "one-step proposal CPU p50", "max", "current as a new model: p50", "max"], rows),
           "", "Each proposal is a new model version (new objects made just before it, as the executive "
               "decodes one; nothing cached per model).  The current model is handed over as the executive's "
               "verify worker holds it: the `state` of the last valid verdict (the structure of the model that "
               "proposal made, its link indexes built).  The last two columns hand it over as a new WorldModel "
               "object instead, which the verifier must compare with its last result.  *max* is "
               "the first, which builds the link indexes (and pays any garbage collection that comes due).", ""]
    whole = []
    for family in args.families:
        for n in (scenarios.QUICK[family] if args.quick else scenarios.FAMILIES[family][0]):
            g, w, m = scenarios.build(family, n)
            res = plan(g, w, m, time_limit=args.time_limit)
            if not res.solved:
                whole.append([f"{family}-{n}", "-", f"no plan to send ({res.status})", "-", "-"])
                continue
            eng = Engine(g)
            st = State.from_model(w)
            for s in res.steps:
                st = eng.apply_step(st, s)
            t0 = time.perf_counter()
            r = Verifier(g).verify(w, st.to_model(), time_limit=args.verify_limit)
            took = time.perf_counter() - t0
            verdict = "accepted" if r.valid else ("time limit" if r.timed_out else f"rejected: {r.reason[:60]}")
            whole.append([f"{family}-{n}", len(res.steps), verdict, fmt_s(took),
                          f"{took / args.verify_limit:.0%} of the limit"])
    out += [table(["whole plan as one proposal", "steps", "verdict", "time", "time ÷ limit"], whole), ""]
    out += [_time_limits(), ""]
    return "\n".join(out)


def _time_limits() -> str:
    """tables-5's whole plan as one proposal (about 2 s to verify) under shorter limits:
    each must end in a "time limit" reply, not "invalid", at most 10 % past its limit."""
    from agm.planner import plan
    from agm.rewrite import Engine
    from agm.state import State
    from agm.verify import Verifier

    g, w, m = scenarios.build("tables", 5)
    res = plan(g, w, m)
    eng = Engine(g)
    st = State.from_model(w)
    for s in res.steps:
        st = eng.apply_step(st, s)
    proposal = st.to_model()
    rows = []
    for limit in (0.01, 0.05, 0.2, 1.0):
        v = Verifier(g)      # (a new one each time: nothing learnt from the last)
        t0 = time.perf_counter()
        r = v.verify(w, proposal, time_limit=limit)
        took = time.perf_counter() - t0
        verdict = "accepted" if r.valid else ("time limit" if r.timed_out else f"rejected: {r.reason[:60]}")
        rows.append([fmt_s(limit), verdict, fmt_s(took), f"{took / limit:.2f}"])
    return "\n".join([table(["tables-5 whole plan, time limit", "verdict", "time", "time ÷ limit"], rows), "",
                      "A proposal cut by its limit is answered \"verification time limit\" (never invalid); "
                      "target: time ÷ limit ≤ 1.10."])


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} / {five:.2f} / {fifteen:.2f} on {os.cpu_count()} cores"


def main(argv=None) -> int:
    if argv is None and len(sys.argv) > 1 and sys.argv[1] == "--one":
        a = sys.argv[2:]
        print(json.dumps(one(a[0], int(a[1]), a[2], a[3], float(a[4]), a[5] if len(a) > 5 else None)))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="the smaller sizes of each family")
    ap.add_argument("--families", default=",".join(scenarios.FAMILIES),
                    help=f"comma-separated, from {', '.join(scenarios.FAMILIES)}")
    ap.add_argument("--time-limit", type=float, default=60.0, help="seconds per planning run (default 60)")
    ap.add_argument("--repeat", type=int, default=3,
                    help="fresh processes per measurement under 5 s; the median is shown (default 3)")
    ap.add_argument("--verify-limit", type=float, default=5.0, help="verification time limit (default 5 s)")
    ap.add_argument("--markdown", help="also write the tables to this file")
    args = ap.parse_args(argv)
    args.families = [f for f in args.families.split(",") if f]
    before = load()
    text = "\n".join(["## Planning: a request's cost, native vs Fast Downward (fresh processes, same run)", "",
                      f"Before: {before}.", "", planning(args),
                      "## Verification", "", f"Whole plans are sent with a {args.verify_limit:g} s time limit.", "",
                      verification(args), f"After: {load()}.", ""])
    print(text)
    if args.markdown:
        Path(args.markdown).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
