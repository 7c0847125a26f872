"""Benchmarks: the native planner against Fast Downward on the project's own
PDDL export, in the same run; verification; growth with world size.

    python benchmarks/run.py [--quick] [--fd-time-limit S] [--markdown FILE]

Native times are in-process medians of repeated plan() calls (grammar
compilation and heuristic construction included).  Fast Downward times are
whole runs (translate + search, as a process), the baseline named in the
issue.  Targets: mug plan <= 5 ms and >= 50x faster than Fast Downward;
rooms-4 <= 1 s; verifying a one-step proposal <= 1 ms on a 200-symbol model.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import scenarios

from agm.planner import plan
from agm.rewrite import Engine
from agm.state import State
from agm.verify import Verifier


def timed(fn, min_runs: int = 3, budget: float = 1.0):
    times, out = [], None
    t_end = time.perf_counter() + budget
    while len(times) < min_runs or (time.perf_counter() < t_end and len(times) < 200):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
        if times[-1] > budget:
            break
    return statistics.median(times), out


def fmt_s(s: float | None) -> str:
    if s is None:
        return "-"
    return f"{s * 1000:.2f} ms" if s < 1 else f"{s:.2f} s"


def table(headers, rows) -> str:
    widths = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(headers)]
    line = "| " + " | ".join(str(h).ljust(w) for h, w in zip(headers, widths)) + " |"
    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    body = ["| " + " | ".join(str(c).ljust(w) for c, w in zip(r, widths)) + " |" for r in rows]
    return "\n".join([line, sep, *body])


def planning(args) -> str:
    from agm.fastdownward import solve

    rows = []
    for name, (g, w, m) in scenarios.planning_cases():
        if args.quick and name not in ("mug (paper)", "rooms-2", "world+40 rooms"):
            continue
        row = [name, len(w.symbols)]
        for mode in ("optimal", "fast"):
            t, res = timed(lambda: plan(g, w, m, mode=mode, time_limit=args.native_time_limit),
                           budget=args.native_time_limit)
            row += [f"{len(res.steps)}/{res.cost:g}" if res.solved else res.status.value, fmt_s(t)]
        fd = solve(g, w, m, mode="optimal", time_limit=args.fd_time_limit)
        native_t = _parse(row[3])
        row += [f"{len(fd.steps)}/{fd.cost:g}" if fd.solved else fd.status.value, fmt_s(fd.seconds),
                f"{fd.seconds / native_t:.0f}x" if fd.solved and native_t else "-", fd.pool]
        rows.append(row)
        print(f"  {name}: done", file=sys.stderr, flush=True)
    return table(["problem", "symbols", "native optimal steps/cost", "time", "native fast steps/cost", "time",
                  "FD optimal (lmcut) steps/cost", "FD whole run", "FD / native optimal", "FD pool"], rows)


def _parse(text: str) -> float | None:
    if text.endswith(" ms"):
        return float(text[:-3]) / 1000
    if text.endswith(" s"):
        return float(text[:-2])
    return None


def verification(args) -> str:
    rows = []
    for extra in (0, 40, 100):
        g, w, m = scenarios.bigger_world(extra)
        res = plan(g, w, m)
        eng = Engine(g)
        v = Verifier(g, eng)
        st = State.from_model(w)
        states = [st]
        for s in res.steps:
            states.append(eng.apply_step(states[-1], s))
        models = [s.to_model() for s in states]
        one, whole = [], []
        for _ in range(1 if args.quick else 5):
            for a, b in zip(models, models[1:]):
                t0 = time.perf_counter()
                out = v.verify(a, b)
                one.append(time.perf_counter() - t0)
                assert out.valid
            t0 = time.perf_counter()
            assert v.verify(models[0], models[-1]).valid
            whole.append(time.perf_counter() - t0)
        one.sort()
        rows.append([len(w.symbols), fmt_s(statistics.median(one)), fmt_s(one[int(len(one) * 0.99) - 1]),
                     fmt_s(statistics.median(whole))])
    return table(["model symbols", "one-step proposal p50", "p99", "whole 14-step proposal p50"], rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="a few problems only")
    ap.add_argument("--fd-time-limit", type=float, default=60.0)
    ap.add_argument("--native-time-limit", type=float, default=60.0)
    ap.add_argument("--markdown", help="also write the tables to this file")
    args = ap.parse_args(argv)
    out = ["## Planning: native vs Fast Downward (same run, same machine)", "", planning(args), "",
           "## Verification (in-process, structure only)", "", verification(args), ""]
    text = "\n".join(out)
    print(text)
    if args.markdown:
        Path(args.markdown).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
