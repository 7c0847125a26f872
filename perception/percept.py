"""What perception reports of one depth frame (``perception.scene.perceive``): the
floor, walls, round table tops, objects on them and obstacles, in the robot's
odometry frame (metres), and the pipeline's tunable settings.  perception.wire
puts these on the wire."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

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

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Percept":
        """Inverse of to_dict (trusts its input: perception.wire validates first)."""
        def build(kind, x):
            return kind(**{f.name: tuple(float(c) for c in x[f.name]) if isinstance(x[f.name], (list, tuple))
                           else x[f.name] for f in fields(kind)})
        return cls(*[[build(kind, x) for x in d[name]] for name, kind in ELEMENTS.items()],
                   {str(k): float(v) for k, v in d["timings"].items()}, int(d["points"]))


ELEMENTS = {"floor": Floor, "walls": Wall, "tables": Table, "objects": Object, "obstacles": Obstacle}


@dataclass(frozen=True)
class Params:
    max_height: float = 2.3         # ignore anything above (the walls' top edge)
    max_range: float = 12.0         # ... or farther than this (horizontally) from the sensor
    floor_band: float = 0.15        # floor candidates: z below this
    floor_tol: float = 0.012        # floor inliers (6 sigma of 2 mm noise)
    wall_tol: float = 0.02
    wall_length: float = 1.0        # a wall spans more than this horizontally ...
    wall_height: float = 1.2        # ... and this vertically,
    wall_top: float = 1.0           # ... or, cut by the view, reaches above this (no furniture
    wall_cut: float = 0.4           # does) and spans this vertically; or it is the room's edge
    wall_piece: float = 0.3         # shorter tall planes (and room-edge strips over wall_strip)
    wall_strip: float = 0.1         # are dropped, not reported: pieces of walls the view cuts
    table_band: tuple = (0.55, 1.1)
    table_tol: float = 0.008
    table_radius: tuple = (0.25, 0.8)   # the room's are 0.35..0.5
    table_cell: float = 0.03        # grid of the table-top pieces
    object_height: float = 0.45     # objects on a table: up to this above its top
    object_cell: float = 0.015
    cell: float = 0.03              # obstacle grid
    bridge: int = 2                 # dilation (cells): gaps up to 2 * bridge cells are bridged
    min_points: int = 30            # smallest obstacle reported
    object_points: int = 12         # smallest object (a mug 5 m away gives ~20 points)
    seed: int = 0
