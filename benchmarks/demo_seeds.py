"""The paper's experiment over many rooms: `agm demo --seed N` for N seeds.

    .venv/bin/python benchmarks/demo_seeds.py [--seeds 20] [--speed 1] [--markdown docs/demo.md]

Prints one row per seed (success, mission time, replans, fit errors) and a
summary against the targets: success rate >= 95 %, mission time <= 30 s wall
(the paper's real robot: 94.4 s), mug centre <= 3 cm, table radius <= 2 cm,
wall distances <= 5 cm.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAPER_SECONDS = 94.4
TARGET_SECONDS = 30.0


def one(seed: int, speed: float, extra: list[str]) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "agm.cli", "demo", "--json", "--seed", str(seed), "--speed", str(speed),
                        *extra], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    try:
        rep = json.loads(p.stdout)
    except json.JSONDecodeError:
        rep = {"success": False, "mission_seconds": None, "errors": {}, "events": [], "error": p.stderr[-300:]}
    rep["wall_seconds"] = time.monotonic() - t
    return rep


def fmt(v, spec=".1f") -> str:
    return "-" if v is None else format(v, spec)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--speed", type=float, default=1.0, help="sim speed-up (1: real time)")
    ap.add_argument("--markdown", help="also write the table here")
    ap.add_argument("extra", nargs="*", help="more `agm demo` arguments (after --)")
    args = ap.parse_args()
    rows = []
    head = "| seed | success | mission s | plans | accepted | refuted | mug cm | table r cm | walls cm |"
    lines = [head, "|---:|:---:|---:|---:|---:|---:|---:|---:|---:|"]
    print(head, flush=True)
    for seed in range(args.first, args.first + args.seeds):
        r = one(seed, args.speed, args.extra)
        rows.append(r)
        ev = r.get("events", [])
        plans = sum(e["event"].startswith("plan:") for e in ev)
        acc = [e for e in ev if e["source"] not in ("executive", "planner")
               and not e["event"].startswith(("plan", "rejected"))]
        refuted = sum(e["event"] in ("modelNotTable", "modelNotMug", "modelTableWithoutMug") for e in acc)
        e = r.get("errors", {})
        line = (f"| {seed} | {'yes' if r['success'] else 'NO'} | {fmt(r.get('mission_seconds'))} | {plans} | "
                f"{len(acc)} | {refuted} | {fmt(e.get('mug_centre_cm'), '.2f')} | "
                f"{fmt(e.get('table_radius_cm'), '.2f')} | {fmt(e.get('wall_distance_cm'), '.2f')} |")
        lines.append(line)
        print(line, flush=True)
    ok = [r for r in rows if r["success"]]
    times = [r["mission_seconds"] for r in ok]
    summary = [f"success: {len(ok)}/{len(rows)} = {100 * len(ok) / len(rows):.0f} % (target >= 95 %)"]
    if times:
        med = statistics.median(times)
        summary.append(f"mission time (successful runs, sim speed {args.speed:g}): median {med:.1f} s, "
                       f"max {max(times):.1f} s (target <= {TARGET_SECONDS:g} s: {med / TARGET_SECONDS:.2f}x of it; "
                       f"the paper's robot {PAPER_SECONDS} s: {med / PAPER_SECONDS:.2f}x)")
        for k in ("mug_centre_cm", "table_radius_cm", "wall_distance_cm"):
            vals = [r["errors"][k] for r in ok]
            summary.append(f"{k}: median {statistics.median(vals):.2f}, max {max(vals):.2f}")
    print("\n".join(summary))
    if args.markdown:
        Path(args.markdown).write_text("\n".join(lines) + "\n\n" + "\n".join(f"- {s}" for s in summary) + "\n")
    return 0 if len(ok) >= 0.95 * len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
