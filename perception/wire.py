"""Perception on the wire (keys ``agm/<robot>/perception/*``): a Percept as msgpack, the scan
reply (the Percept plus where the cloud was taken), and the sim's cloud (``sim.wire``).

Decoding validates every field, in agm.protocol's style: a bad payload raises ProtocolError
naming the field (``scan.percept.walls[1].normal: expected 3 numbers, got [0.0, 1.0]``).
Field types come from the dataclasses in perception.percept, so there is one definition.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from agm.protocol import ProtocolError, pack, unpack
from sim.wire import Cloud, decode_cloud, encode_cloud  # noqa: F401  (the cloud's one definition)

from .percept import ELEMENTS, Percept

KINDS = ("cylinder", "sphere", "unknown")


def _number(v, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ProtocolError(where, f"expected a finite number, got {v!r:.60}")
    return float(v)


def _vector(v, n: int, where: str) -> tuple:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise ProtocolError(where, f"expected {n} numbers, got {v!r:.60}")
    return tuple(_number(x, where) for x in v)


def _value(v, kind: str, where: str):
    """Check one field against its annotation in perception.percept (a string, e.g. 'Vec3 | None')."""
    if kind.endswith(" | None"):
        return None if v is None else _value(v, kind[:-7], where)
    if v is None:
        raise ProtocolError(where, "missing")
    if kind in ("Vec2", "Vec3"):
        return _vector(v, int(kind[-1]), where)
    if kind == "float":
        return _number(v, where)
    if kind == "int":
        if isinstance(v, bool) or not isinstance(v, int):
            raise ProtocolError(where, f"expected an integer, got {v!r:.60}")
        return v
    if kind == "str":
        if not isinstance(v, str):
            raise ProtocolError(where, f"expected a string, got {v!r:.60}")
        return v
    raise TypeError(f"perception.wire: no check for field type {kind!r}")  # a scene.py change


def percept_from_dict(d, what: str = "percept") -> Percept:
    if not isinstance(d, dict):
        raise ProtocolError(what, "missing" if d is None else f"expected a map, got {type(d).__name__}")
    lists = {}
    for name, cls in ELEMENTS.items():
        items = d.get(name)
        if not isinstance(items, list):
            raise ProtocolError(f"{what}.{name}", "missing" if items is None else "expected a list")
        out = []
        for i, x in enumerate(items):
            at = f"{what}.{name}[{i}]"
            if not isinstance(x, dict):
                raise ProtocolError(at, f"expected a map, got {type(x).__name__}")
            out.append(cls(**{f.name: _value(x.get(f.name), f.type, f"{at}.{f.name}") for f in fields(cls)}))
        lists[name] = out
    if len(lists["floor"]) > 1:
        raise ProtocolError(f"{what}.floor", "more than one floor")
    ntab = len(lists["tables"])
    for i, o in enumerate(lists["objects"]):
        if o.kind not in KINDS:
            raise ProtocolError(f"{what}.objects[{i}].kind", f"{o.kind!r} is not one of {', '.join(KINDS)}")
        if not 0 <= o.table < ntab:
            raise ProtocolError(f"{what}.objects[{i}].table", f"no table {o.table} ({ntab} tables)")
    for i, o in enumerate(lists["obstacles"]):
        if not -1 <= o.table < ntab:
            raise ProtocolError(f"{what}.obstacles[{i}].table", f"no table {o.table} ({ntab} tables)")
    timings = d.get("timings", {})
    if not isinstance(timings, dict) or not all(isinstance(k, str) for k in timings):
        raise ProtocolError(f"{what}.timings", "expected a map of stage -> ms")
    return Percept(**lists, timings={k: _number(v, f"{what}.timings.{k}") for k, v in timings.items()},
                   points=_value(d.get("points", 0), "int", f"{what}.points"))


def encode_percept(p: Percept) -> bytes:
    return pack(p.to_dict())


def decode_percept(payload: bytes, what: str = "percept") -> Percept:
    return percept_from_dict(unpack(payload, what), what)


# -- the scan reply ----------------------------------------------------------------------

@dataclass
class Scan:
    """What ``perception/scan`` replies and ``perception/primitives`` carries."""
    percept: Percept
    stamp: float                           # the body's clock when the cloud was taken
    odometry: tuple[float, float, float]   # base pose (x, y, yaw) in the odometry frame
    head: tuple[float, float]              # head yaw, pitch
    camera: np.ndarray                     # 4x4 camera -> odometry
    frame: str = "odom"


def encode_scan(percept: Percept, cloud: Cloud) -> bytes:
    return pack({"percept": percept.to_dict(), "stamp": float(cloud.stamp), "frame": "odom",
                 "odometry": [float(v) for v in cloud.odometry], "head": [float(v) for v in cloud.head],
                 "camera": [float(v) for v in np.asarray(cloud.camera).ravel()]})


def decode_scan(payload: bytes, what: str = "scan") -> Scan:
    d = unpack(payload, what)
    if d.get("frame") != "odom":
        raise ProtocolError(f"{what}.frame", f"expected 'odom', got {d.get('frame')!r:.40}")
    return Scan(percept_from_dict(d.get("percept"), f"{what}.percept"), _number(d.get("stamp"), f"{what}.stamp"),
                _vector(d.get("odometry"), 3, f"{what}.odometry"), _vector(d.get("head"), 2, f"{what}.head"),
                np.array(_vector(d.get("camera"), 16, f"{what}.camera")).reshape(4, 4))


__all__ = ["Cloud", "Scan", "decode_cloud", "decode_percept", "decode_scan", "encode_cloud",
           "encode_percept", "encode_scan", "percept_from_dict"]
