"""Perception as a service: queryable ``perception/scan``.

A query without a body fetches a cloud from ``sim/cloud`` (any body: the sim or a real robot),
runs ``perceive`` and replies the scan (agm.runtime.messages.percept: the Percept plus the cloud's stamp,
odometry, head and camera pose); the scan is also put on ``perception/primitives`` for whoever
listens.  A query whose body is a cloud message perceives that cloud instead (replayed or
recorded frames).  A bad cloud, a body that does not answer, or a failed perception is an
error reply (``{code, reason}``) and a log line; the service stays up.  One worker thread
runs the queries in arrival order: perception is CPU-bound, and two at once would only slow
each other down.

Settings keys: ``cloud_timeout`` (s, default 5; the sim's first render of a process can take
10 s, so an unanswered get is retried once).
"""
from __future__ import annotations

import logging
import threading
import time

import numpy as np

from agm.runtime.messages.body import decode_cloud
from agm.runtime.messages.percept import encode_scan
from agm.runtime.node import InOrder, Node
from agm.runtime.protocol import encode_error

from .scene import Params, perceive

log = logging.getLogger("agm.perception")
UNAVAILABLE = "unavailable"


class PerceptionService:
    def __init__(self, params: Params | None = None, cloud_timeout: float = 5.0, retries: int = 1):
        self.params = params or Params()
        self.cloud_timeout, self.retries = cloud_timeout, retries
        self.node: Node | None = None

    def warm_up(self) -> float:
        """Perceive a made-up frame (floor, a wall, a table top with a ball on it): the first
        call of each stage imports Open3D and parts of SciPy (about a second in all)."""
        t = time.monotonic()
        perceive(warm_up_cloud(), np.array([0.0, 0.0, 1.2]), self.params)
        return time.monotonic() - t

    def serve(self, node: Node, stop: threading.Event) -> None:
        self.node = node
        work = InOrder(node, log)
        work.queryable(node.keys.perception_scan, self._scan, what="cloud")
        node.announce()
        work.serve(stop)

    def _fetch(self) -> tuple[bytes | None, str]:
        """(cloud payload, '') or (None, why not)."""
        k = self.node.keys
        for attempt in range(1 + self.retries):
            a = self.node.get_one(k.sim_cloud, timeout=self.cloud_timeout)
            if a is None:
                log.info("no reply on %s within %.0f s (try %d)", k.sim_cloud, self.cloud_timeout, attempt + 1)
                continue
            if not a.ok:
                return None, f"{k.sim_cloud} replied an error: {a.payload[:200]!r}"
            return a.payload, ""
        return None, f"no reply on {k.sim_cloud} ({1 + self.retries} tries of {self.cloud_timeout:g} s)"

    def _scan(self, q, payload: bytes) -> None:
        k = self.node.keys
        if not payload:
            payload, why = self._fetch()
            if payload is None:
                log.warning("scan: %s", why)
                self.node.reply_err(q, encode_error(UNAVAILABLE, why))
                return
        cloud = decode_cloud(payload)        # a bad one: InOrder replies 'malformed', naming the field
        percept = perceive(cloud.points, cloud.origin, self.params)
        out = encode_scan(percept, cloud)
        log.info("scan of %d points in %.1f ms: %d walls, %d tables, %d objects, %d obstacles", percept.points,
                 percept.timings.get("total", 0.0), len(percept.walls), len(percept.tables),
                 len(percept.objects), len(percept.obstacles))
        self.node.reply(q, k.perception_scan, out)
        self.node.put(k.perception_primitives, out)



def from_settings(comp: dict) -> PerceptionService:
    return PerceptionService(cloud_timeout=float(comp.get("cloud_timeout", 5.0)))


def warm_up_cloud(seed: int = 0) -> np.ndarray:
    """A small cloud in the odometry frame that exercises every stage of ``perceive``."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(np.arange(0.5, 4.0, 0.04), np.arange(-1.5, 1.5, 0.04)), -1).reshape(-1, 2)
    floor = np.c_[g, np.zeros(len(g))]
    wy, wz = np.meshgrid(np.arange(-1.5, 1.5, 0.04), np.arange(0.0, 2.2, 0.04))
    wall = np.c_[np.full(wy.size, 4.0), wy.ravel(), wz.ravel()]
    r, a = np.sqrt(rng.uniform(0, 0.4 ** 2, 900)), rng.uniform(0, 2 * np.pi, 900)
    top = np.c_[2.0 + r * np.cos(a), r * np.sin(a), np.full(900, 0.75)]
    u, v = rng.uniform(0, np.pi, 300), rng.uniform(0, 2 * np.pi, 300)
    ball = np.c_[2.0 + 0.06 * np.sin(u) * np.cos(v), 0.06 * np.sin(u) * np.sin(v), 0.81 + 0.06 * np.cos(u)]
    pts = np.concatenate([floor, wall, top, ball])
    return (pts + rng.normal(0, 0.002, pts.shape)).astype(np.float32)
