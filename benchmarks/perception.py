"""Perception benchmark: per-frame time of ``agm_services.perception.scene.perceive`` on 50k-point frames of
the sim's rooms, against a baseline in the same run, plus the accuracy on those frames.

    python benchmarks/perception.py [--frames 30] [--points 50000] [--source synthetic|sim]
                                    [--markdown FILE]

Frames: ``synthetic`` ray-casts ``sim.layout`` rooms in numpy (sim.synthetic: the sim's
geometry and camera, 2 mm depth noise) from random free poses, half of them looking at a table;
``sim`` renders them with SAPIEN (sim.scene.Simulation, no noise).  Each frame is cut to
``--points`` random points.  Baseline: the textbook legacy-Open3D pipeline, i.e.
``voxel_down_sample`` (2 cm), ``segment_plane`` (2 cm, 1000 iterations) six times, then
``cluster_dbscan`` (5 cm) on the rest: planes and clusters only, no fits, so a lower bound on
what that approach costs.  Target: perceive() <= 50 ms per 50k-point frame.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
HERE = str(ROOT / "benchmarks")
# this file is "perception" too: the package must win, so the benchmarks folder goes last
sys.path[:] = [str(ROOT)] + [p for p in sys.path if Path(p or ".").resolve() != Path(HERE)] + [HERE]

from tables import table

from agm_services.perception.scene import perceive
from agm_sim.layout import make_layout
from agm_sim.synthetic import render, truth

TARGET_MS = 50.0
STAGES = ("floor", "walls", "tables", "objects", "obstacles", "total")


def _pose(layout, rng, k):
    """A free base pose; even frames look at a table (head pitched at its top), odd ones anywhere."""
    while True:
        x = rng.uniform(-layout.width / 2 + 0.4, layout.width / 2 - 0.4)
        y = rng.uniform(-layout.depth / 2 + 0.4, layout.depth / 2 - 0.4)
        if all(math.hypot(x - i.x, y - i.y) > i.footprint + 0.3 for i in layout.items):
            break
    if k % 2:
        return (x, y, rng.uniform(-math.pi, math.pi)), (0.0, rng.uniform(-0.6, 0.0))
    t = layout.of_kind("table")[(k // 2) % 2]
    d = math.hypot(t.x - x, t.y - y)
    return (x, y, math.atan2(t.y - y, t.x - x)), (0.0, -math.atan2(1.2 - t.dims["height"], d))


def frames(n: int, points: int, source: str):
    """[(points, sensor origin, layout)] ."""
    rng = np.random.default_rng(0)
    out = []
    sims = {}
    for k in range(n):
        layout = make_layout(k // 4)
        base, head = _pose(layout, rng, k)
        if source == "sim":
            from agm_sim.scene import Simulation
            if k // 4 not in sims:
                sims = {k // 4: Simulation(layout)}
            sim = sims[k // 4]
            sim.base = np.array(base, dtype=float)   # teleport: the benchmark is about the frames
            sim.head(*head)
            pts, cam = sim.capture()
        else:
            pts, cam, _ = render(layout, base, head, noise=0.002, seed=k)
        if len(pts) > points:
            pts = pts[rng.permutation(len(pts))[:points]]
        out.append((pts, cam[:3, 3], layout))
    return out


def baseline(pts: np.ndarray) -> int:
    import open3d as o3d

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts.astype(np.float64))).voxel_down_sample(0.02)
    for _ in range(6):
        if len(pc.points) < 100:
            break
        _, inl = pc.segment_plane(distance_threshold=0.02, ransac_n=3, num_iterations=1000)
        pc = pc.select_by_index(inl, invert=True)
    if len(pc.points) == 0:
        return 0
    return int(np.max(pc.cluster_dbscan(eps=0.05, min_points=5), initial=-1)) + 1


def _ms(values, q=None) -> str:
    v = sorted(values)
    x = statistics.median(v) if q is None else v[min(len(v) - 1, int(round(q * (len(v) - 1))))]
    return f"{x:.1f} ms"


def accuracy(results) -> str:
    """Worst errors over the frames (each detection against the room's truth)."""
    rows = {"walls: angle (deg) / offset (m)": [], "tables: radius / centre (m)": [],
            "mug: centre (m)": [], "ball: centre (m)": []}
    for p, layout in results:
        tr = truth(layout)
        for w in p.walls:
            rows["walls: angle (deg) / offset (m)"].append(min(
                (math.degrees(math.acos(min(1.0, abs(float(np.dot(n, w.normal)))))),
                 abs(np.sign(np.dot(n, w.normal)) * d - w.d)) for n, d in tr["walls"]))
        for t in p.tables:
            want = min(tr["tables"], key=lambda x: np.linalg.norm(np.subtract(x["center"], t.center)))
            rows["tables: radius / centre (m)"].append(
                (abs(t.radius - want["radius"]), float(np.linalg.norm(np.subtract(want["center"], t.center)))))
        for o in p.objects:
            for name in ("mug", "ball"):
                e = float(np.linalg.norm(np.subtract(o.center, tr[name]["center"])))
                if e < 0.1:
                    rows[f"{name}: centre (m)"].append((e,))
    out = []
    for name, errs in rows.items():
        if not errs:
            out.append([name, 0, "-", "-"])
            continue
        e = np.array(errs)
        out.append([name, len(e), " / ".join(f"{x:.4f}" for x in np.median(e, 0)),
                    " / ".join(f"{x:.4f}" for x in e.max(0))])
    return table(["detections", "n", "median error", "worst error"], out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--points", type=int, default=50_000)
    ap.add_argument("--source", choices=("synthetic", "sim"), default="synthetic")
    ap.add_argument("--markdown", help="also write the tables to this file")
    args = ap.parse_args(argv)
    data = frames(args.frames, args.points, args.source)
    print(f"  {len(data)} frames of {args.points} points ({args.source})", file=sys.stderr, flush=True)
    perceive(data[0][0], data[0][1])           # warm-up: imports Open3D, SciPy parts
    baseline(data[0][0])
    stages = {s: [] for s in STAGES}
    base, results = [], []
    for pts, origin, layout in data:
        p = perceive(pts, origin)
        for s in STAGES:
            stages[s].append(p.timings.get(s, 0.0))
        results.append((p, layout))
        t0 = time.perf_counter()
        baseline(pts)
        base.append((time.perf_counter() - t0) * 1000)
    ours = statistics.median(stages["total"])
    rows = [[s, _ms(stages[s]), _ms(stages[s], 0.9), f"{statistics.median(stages[s]) / TARGET_MS:.2f}"
             if s == "total" else "", ""] for s in STAGES]
    rows.append(["baseline (legacy Open3D planes + DBSCAN)", _ms(base), _ms(base, 0.9),
                 f"{statistics.median(base) / TARGET_MS:.2f}", f"{statistics.median(base) / ours:.1f}x"])
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    text = "\n".join([f"## perceive() per {args.points}-point frame ({args.source}, {len(data)} frames, "
                      f"{os.cpu_count()} cores, load average {load})", "",
                      table(["stage", "median", "p90", "median / 50 ms target", "baseline / perceive"], rows),
                      "", "## Accuracy on those frames", "", accuracy(results), ""])
    print(text)
    if args.markdown:
        Path(args.markdown).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
