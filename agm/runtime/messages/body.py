"""Payloads of the robot's body on the wire (keys ``agm/<robot>/sim/*``):
point clouds, motion commands and their replies, ground truth.

msgpack maps, validated field by field like agm.runtime.protocol's; points travel as
raw little-endian float32 bytes (a 320x240 frame is 0.9 MB, decoded with no
copy).  docs/protocol.md describes them.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, SupportsFloat

import numpy as np

from agm.runtime.protocol import ProtocolError, pack, unpack


@dataclass
class Cloud:
    points: np.ndarray            # (n, 3) float32, odometry frame, metres
    odometry: tuple[float, float, float]   # the base's pose (x, y, yaw) when it was taken
    head: tuple[float, float]     # head yaw, pitch (rad, relative to the base)
    camera: np.ndarray            # 4x4 camera -> odometry (x forward, y left, z up)
    width: int
    height: int
    stamp: float                  # the body's clock (seconds)
    rgb: np.ndarray | None = None  # (n, 3) uint8: each point's colour (an RGB-D camera), if sent

    @property
    def origin(self) -> np.ndarray:
        return self.camera[:3, 3]


def _floats(d: dict[Any, Any], what: str, name: str, n: int) -> list[float]:
    v = d.get(name)
    if not isinstance(v, (list, tuple)) or len(v) != n or not all(isinstance(x, (int, float)) for x in v):
        raise ProtocolError(f"{what}.{name}", f"expected {n} numbers, got {v!r:.60}")
    return [float(x) for x in v]


def _number(d: dict[Any, Any], what: str, name: str) -> float:
    v = d.get(name)
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        raise ProtocolError(f"{what}.{name}", f"expected a number, got {v!r:.60}")
    return float(v)


def encode_cloud(points: np.ndarray, odometry: Iterable[SupportsFloat], head: Iterable[SupportsFloat],
                 camera: np.ndarray, width: int, height: int, stamp: float, rgb: np.ndarray | None = None) -> bytes:
    pts = np.ascontiguousarray(points, dtype="<f4").reshape(-1, 3)
    d: dict[str, object] = {"stamp": float(stamp), "frame": "odom", "odometry": [float(v) for v in odometry],
         "head": [float(v) for v in head], "camera": [float(v) for v in np.asarray(camera).ravel()],
         "width": int(width), "height": int(height), "n": len(pts), "points": pts.tobytes()}
    if rgb is not None:
        d["rgb"] = np.ascontiguousarray(rgb, dtype=np.uint8).reshape(-1, 3).tobytes()
    return pack(d)


def decode_cloud(payload: bytes) -> Cloud:
    what = "cloud"
    d = unpack(payload, what)
    if d.get("frame") != "odom":
        raise ProtocolError(f"{what}.frame", f"expected 'odom', got {d.get('frame')!r:.40}")
    n = d.get("n")
    if not isinstance(n, int) or n < 0:
        raise ProtocolError(f"{what}.n", f"expected a count, got {n!r:.40}")
    raw = d.get("points")
    if not isinstance(raw, bytes) or len(raw) != n * 12:
        size = len(raw) if isinstance(raw, bytes) else type(raw).__name__
        raise ProtocolError(f"{what}.points", f"expected {n} x 3 float32 ({n * 12} bytes), got {size}")
    pts = np.frombuffer(raw, dtype="<f4").reshape(n, 3)
    if not np.isfinite(pts).all():
        raise ProtocolError(f"{what}.points", "not all finite")
    cam = np.array(_floats(d, what, "camera", 16)).reshape(4, 4)
    width, height = d.get("width"), d.get("height")
    if not (isinstance(width, int) and width > 0 and isinstance(height, int) and height > 0):
        raise ProtocolError(f"{what}.width", f"expected positive image sizes, got {[width, height]}")
    rgb = d.get("rgb")
    if rgb is not None:
        if not isinstance(rgb, bytes) or len(rgb) != n * 3:
            size = len(rgb) if isinstance(rgb, bytes) else type(rgb).__name__
            raise ProtocolError(f"{what}.rgb", f"expected {n} x 3 bytes ({n * 3}), got {size}")
        rgb = np.frombuffer(rgb, dtype=np.uint8).reshape(n, 3)
    x, y, yaw = _floats(d, what, "odometry", 3)
    head_yaw, head_pitch = _floats(d, what, "head", 2)
    return Cloud(pts, (x, y, yaw), (head_yaw, head_pitch), cam, width, height, _number(d, what, "stamp"), rgb)


# -- commands -------------------------------------------------------------------------

def encode_command(head: tuple[float, float] | None = None,
                   drive: list[tuple[float, float, float]] | None = None) -> bytes:
    """Turn the head to (yaw, pitch) and/or drive the base: each segment is
    (v m/s, w rad/s, seconds), run in order.  The reply comes when it is done."""
    d: dict[str, object] = {}
    if head is not None:
        d["head"] = [float(v) for v in head]
    if drive is not None:
        d["drive"] = [[float(v) for v in seg] for seg in drive]
    return pack(d)


def decode_command(payload: bytes) -> dict[str, Any]:
    """``{"head": (yaw, pitch), "drive": [(v, w, seconds), ...]}``, each only when sent."""
    what = "command"
    d = unpack(payload, what)
    unknown = sorted(set(d) - {"head", "drive"})
    if unknown:
        raise ProtocolError(f"{what}.{unknown[0]}", "unknown field (expected head, drive)")
    if not d:
        raise ProtocolError(what, "empty command (expected head and/or drive)")
    out: dict[str, Any] = {}
    if "head" in d:
        out["head"] = tuple(_floats(d, what, "head", 2))
    if "drive" in d:
        segs = d["drive"]
        if not isinstance(segs, list):
            raise ProtocolError(f"{what}.drive", "expected a list of [v, w, seconds]")
        drive: list[tuple[float, ...]] = []
        out["drive"] = drive
        for i, seg in enumerate(segs):
            v = _floats({"s": seg}, f"{what}.drive[{i}]", "s", 3)
            if v[2] < 0 or v[2] > 120:
                raise ProtocolError(f"{what}.drive[{i}]", f"duration {v[2]} s is not in [0, 120]")
            drive.append(tuple(v))
    return out


def encode_state(odometry: Iterable[SupportsFloat], head: Iterable[SupportsFloat], sim_time: float,
                 collided: str | None = None) -> bytes:
    """The body after a command; ``collided`` names what the base ran into, if it did."""
    d: dict[str, object] = {"odometry": [float(v) for v in odometry], "head": [float(v) for v in head],
                            "sim_time": float(sim_time)}
    if collided is not None:
        d["collided"] = str(collided)
    return pack(d)


def decode_state(payload: bytes) -> dict[str, Any]:
    d = unpack(payload, "state")
    collided = d.get("collided")
    if collided is not None and not isinstance(collided, str):
        raise ProtocolError("state.collided", f"expected a name, got {collided!r:.40}")
    return {"odometry": tuple(_floats(d, "state", "odometry", 3)), "head": tuple(_floats(d, "state", "head", 2)),
            "sim_time": _number(d, "state", "sim_time"), "collided": collided}


def encode_truth(truth: dict[str, Any]) -> bytes:
    return pack(truth)


def decode_truth(payload: bytes) -> dict[str, Any]:
    d = unpack(payload, "truth")
    for k in ("layout", "robot", "start"):
        if k not in d:
            raise ProtocolError(f"truth.{k}", "missing")
    return d
