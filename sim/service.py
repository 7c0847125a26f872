"""The simulator as a service: the robot's body over Zenoh.

Queryables (docs/protocol.md): ``sim/cloud`` (a depth frame as a point cloud
in the odometry frame), ``sim/command`` (head angles and base motion; the
reply comes when the motion is done) and ``sim/truth`` (the room as built,
for tests and reports).  One worker thread owns the SAPIEN scene: the
renderer is not shared between threads, and commands run in arrival order.

Settings keys: ``seed`` (the layout), ``mug_on`` / ``nearest`` (see
sim.layout), ``width`` / ``height`` (the camera's image), ``noise`` (depth
noise, m), ``speed`` (1.0: motions take their real time; 4.0 four times
faster; 0: instantaneous), ``stream_hz`` (also put a frame on ``sim/cloud``
this many times a second, for viewers; default 0: frames on request only),
``colour`` (send each point's RGB too; default true).
"""

from __future__ import annotations

import logging
import queue
import threading
import time

from agm.protocol import MALFORMED, ProtocolError, encode_error
from agm.runtime.node import Node

from .layout import make_layout
from .scene import Simulation
from .wire import decode_command, encode_cloud, encode_state, encode_truth

log = logging.getLogger("agm.sim")


class SimService:
    def __init__(self, sim: Simulation, speed: float = 1.0, stream_hz: float = 0.0, colour: bool = True):
        self.sim, self.speed, self.stream_hz, self.colour = sim, speed, stream_hz, colour
        self.jobs: queue.Queue = queue.Queue()
        self.node: Node | None = None

    def warm_up(self) -> float:
        """Render once: the first frame of a process compiles shaders (seconds)."""
        t = time.monotonic()
        self.sim.capture()
        return time.monotonic() - t

    def serve(self, node: Node, stop: threading.Event) -> None:
        self.node = node
        k = node.keys
        for key, fn in ((k.sim_cloud, self._cloud), (k.sim_command, self._command), (k.sim_truth, self._truth)):
            node.queryable(key, lambda q, fn=fn, key=key: self.jobs.put((fn, key, q, _payload(q))))
        node.announce()
        next_frame = time.monotonic()
        while not stop.is_set():
            if self.stream_hz > 0 and time.monotonic() >= next_frame:
                next_frame = time.monotonic() + 1.0 / self.stream_hz
                node.put(k.sim_cloud, self._frame())
            try:
                fn, key, q, payload = self.jobs.get(timeout=0.2 if self.stream_hz <= 0
                                                    else max(0.0, next_frame - time.monotonic()))
            except queue.Empty:
                continue
            try:
                fn(key, q, payload)
            except ProtocolError as e:
                log.warning("bad %s request: %s", key.rsplit("/", 1)[-1], e)
                node.reply_err(q, encode_error(MALFORMED, str(e)))
            except Exception as e:  # noqa: BLE001 - one bad request must not stop the body
                log.exception("%s failed", key)
                node.reply_err(q, encode_error("error", f"{type(e).__name__}: {e}"))
            finally:
                q.drop()

    def _state(self) -> bytes:
        return encode_state(self.sim.odometry(), self.sim.head_angles, self.sim.sim_time, self.sim.collided)

    def _frame(self) -> bytes:
        pts, cam, rgb = self.sim.capture_rgbd(self.colour)
        return encode_cloud(pts, self.sim.odometry(), self.sim.head_angles, cam, self.sim.width, self.sim.height,
                            self.sim.sim_time, rgb)

    def _cloud(self, key, q, _payload) -> None:
        self.node.reply(q, key, self._frame())

    def _command(self, key, q, payload) -> None:
        cmd = decode_command(payload)
        self.sim.collided = None
        took = 0.0
        if "head" in cmd:
            took += self.sim.head(*cmd["head"])
        for v, w, secs in cmd.get("drive", []):
            took += self.sim.drive(v, w, secs)
            if self.sim.collided is not None:
                log.warning("the base ran into %s at %s", self.sim.collided, self.sim.odometry())
                break       # the rest of the motion assumed it got there
        if self.speed > 0:
            time.sleep(took / self.speed)
        self.node.reply(q, key, self._state())

    def _truth(self, key, q, _payload) -> None:
        self.node.reply(q, key, encode_truth(self.sim.truth()))


def _payload(q) -> bytes:
    return q.payload.to_bytes() if q.payload is not None else b""


def from_settings(comp: dict) -> SimService:
    layout = make_layout(int(comp.get("seed", 0)), comp.get("mug_on"), comp.get("nearest"))
    sim = Simulation(layout, int(comp.get("width", 320)), int(comp.get("height", 240)),
                     noise=float(comp.get("noise", 0.0)), seed=int(comp.get("seed", 0)))
    return SimService(sim, float(comp.get("speed", 1.0)), float(comp.get("stream_hz", 0.0)),
                      bool(comp.get("colour", True)))
