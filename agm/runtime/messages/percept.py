"""What perception reports of one depth frame, and how it travels (keys
``agm/<robot>/perception/*``): the floor, walls, round table tops, objects on them and
obstacles, in the robot's odometry frame (metres); a Percept as msgpack, and the scan reply
(the Percept plus where the cloud was taken).  Perception produces these, the body agent
consumes them: the one definition both sides import.

Decoding validates every field, in agm.runtime.protocol's style: a bad payload raises
ProtocolError naming the field (``scan.percept.walls[1].normal: expected 3 numbers, got [0.0, 1.0]``).
Field types come from the dataclasses below.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Literal, overload

import numpy as np

from ..protocol import ProtocolError, pack, unpack
from .body import Cloud

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


@dataclass
class Floor:
    normal: Vec3          # unit, up
    d: float              # normal . x + d = 0
    points: int
    rms: float


@dataclass
class Wall:
    normal: Vec3          # unit, horizontal, pointing toward the sensor
    d: float              # normal . x + d = 0
    start: Vec2           # the visible extent's ends, on the floor (x, y)
    end: Vec2
    height: float         # visible vertical extent (m)
    points: int
    rms: float


@dataclass
class Table:
    center: Vec2
    z: float              # top surface height
    radius: float         # circle fitted to the top's outline
    points: int
    rms: float            # of the outline's circle fit


@dataclass
class Object:
    kind: str             # "cylinder" | "sphere" | "unknown"
    table: int            # index into Percept.tables
    center: Vec3          # cylinder: middle of its axis; sphere: centre
    radius: float
    bottom: Vec3 | None   # cylinder end centres (None for spheres)
    top: Vec3 | None
    points: int
    rms: float            # distance of the points to the fitted surface


@dataclass
class Obstacle:
    center: Vec2          # smallest circle holding the cluster's footprint
    radius: float
    zmin: float
    zmax: float
    points: int
    table: int            # index of the table top in this cluster, -1 if none
    wall_gap: float | None  # distance to the nearest detected wall (None: no wall seen)


@dataclass
class Percept:
    floor: list[Floor] = field(default_factory=list)
    walls: list[Wall] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    objects: list[Object] = field(default_factory=list)
    obstacles: list[Obstacle] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)   # stage -> ms
    points: int = 0                                          # finite input points

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Percept:
        """Inverse of to_dict (trusts its input: percept_from_dict validates first)."""
        def build(kind: type[Element], x: dict[str, Any]) -> Element:
            kw: dict[str, Any] = {f.name: tuple(float(c) for c in x[f.name]) if isinstance(x[f.name], (list, tuple))
                                  else x[f.name] for f in fields(kind)}   # lists back to the fields' tuples
            return kind(**kw)
        # name -> elements: each list is of the kind ELEMENTS names, for the field of that name
        lists: dict[str, list[Any]] = {name: [build(kind, x) for x in d[name]] for name, kind in ELEMENTS.items()}
        return cls(**lists, timings={str(k): float(v) for k, v in d["timings"].items()}, points=int(d["points"]))


Element = Floor | Wall | Table | Object | Obstacle
ELEMENTS: dict[str, type[Element]] = {"floor": Floor, "walls": Wall, "tables": Table, "objects": Object,
                                      "obstacles": Obstacle}   # Percept's lists, in its field order


KINDS = ("cylinder", "sphere", "unknown")


def _number(v: object, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ProtocolError(where, f"expected a finite number, got {v!r:.60}")
    return float(v)


@overload
def _vector(v: object, n: Literal[2], where: str) -> Vec2: ...
@overload
def _vector(v: object, n: Literal[3], where: str) -> Vec3: ...
@overload
def _vector(v: object, n: int, where: str) -> tuple[float, ...]: ...
def _vector(v: object, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise ProtocolError(where, f"expected {n} numbers, got {v!r:.60}")
    return tuple(_number(x, where) for x in v)


def _int(v: object, where: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise ProtocolError(where, f"expected an integer, got {v!r:.60}")
    return v


def _value(v: object, kind: str, where: str) -> object:
    """Check one field against its annotation in agm.runtime.messages.percept (a string, e.g. 'Vec3 | None')."""
    if kind.endswith(" | None"):
        return None if v is None else _value(v, kind[:-7], where)
    if v is None:
        raise ProtocolError(where, "missing")
    if kind in ("Vec2", "Vec3"):
        return _vector(v, int(kind[-1]), where)
    if kind == "float":
        return _number(v, where)
    if kind == "int":
        return _int(v, where)
    if kind == "str":
        if not isinstance(v, str):
            raise ProtocolError(where, f"expected a string, got {v!r:.60}")
        return v
    raise TypeError(f"agm.runtime.messages.percept: no check for field type {kind!r}")  # a scene.py change


def percept_from_dict(d: object, what: str = "percept") -> Percept:
    if not isinstance(d, dict):
        raise ProtocolError(what, "missing" if d is None else f"expected a map, got {type(d).__name__}")
    lists: dict[str, list[Any]] = {}   # as in Percept.from_dict
    for name, cls in ELEMENTS.items():
        items = d.get(name)
        if not isinstance(items, list):
            raise ProtocolError(f"{what}.{name}", "missing" if items is None else "expected a list")
        out: list[Element] = []
        for i, x in enumerate(items):
            at = f"{what}.{name}[{i}]"
            if not isinstance(x, dict):
                raise ProtocolError(at, f"expected a map, got {type(x).__name__}")
            # f.type is the annotation's text: this module postpones annotations
            kw: dict[str, Any] = {f.name: _value(x.get(f.name), str(f.type), f"{at}.{f.name}") for f in fields(cls)}
            out.append(cls(**kw))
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
                   points=_int(d.get("points", 0), f"{what}.points"))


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

