"""Benchmark problems: the paper's mug mission and scaled variants.

- ``mug``: the paper's (section 7): 14 steps.
- ``obstacles-N``: the room is already modelled and N obstacles are known;
  find a mug on one of them.
- ``rooms-K``: K unmodelled rooms in a row, joined by doors (grammar
  ``mug-rooms.aggl``): model every room, find a mug in the last.
- ``world+S``: the paper's mission in a world that also holds S other,
  already modelled rooms (5 symbols each): how time grows with world size.

Families for growth (``FAMILIES``: name -> sizes and a builder), each a line of
docs/benchmarks.md with its growth exponent:

- ``rooms``: K unmodelled rooms (above), K = 1..6.
- ``tables``: the paper's room, with N distinct tables in it, each holding a mug.
- ``every-room``: K unmodelled rooms, a table holding a mug in every one.
- ``unknowns``: the room modelled, N unknown obstacles (``obstacles-N``).
- ``world``: the paper's mission in a world of S symbols (already modelled rooms).
"""

from __future__ import annotations

from pathlib import Path

from agm import load_grammar, load_mission, load_world, parse_mission
from agm.model import WorldModel

GRAMMARS = Path(__file__).resolve().parent.parent / "grammars"


def paper():
    return (load_grammar(GRAMMARS / "mug.aggl"), load_world(GRAMMARS / "mug-world.xml"),
            load_mission(GRAMMARS / "mug-mission.aggt"))


def add_modelled_room(w: WorldModel, robot_inside: bool = False) -> int:
    """A room with its four walls, as the paper's rules leave it."""
    base = w.next_id()
    room, walls = base, [base + i for i in range(1, 5)]
    w.add_symbol(room, "room")
    for x in walls:
        w.add_symbol(x, "wall")
        w.add_link(room, x, "wall")
    for a, b in zip(walls, walls[1:] + walls[:1]):
        w.add_link(a, b, "next")
    if robot_inside:
        for label in ("in", "yaw", "walls"):
            w.add_link(1, room, label)
        w.add_link(1, walls[-1], "looks")
    return room


def obstacles(n: int):
    g, _, _ = paper()
    w = WorldModel()
    w.add_symbol(1, "robot")
    room = add_modelled_room(w, robot_inside=True)
    for _ in range(n):
        o = w.next_id()
        w.add_symbol(o, "obstacle")
        w.add_link(o, room, "in")
    m = parse_mission(f"{{ 1:robot {room}:room t:table m:mug 1->{room}(in) t->{room}(in) m->t(in) }}",
                      f"obstacles-{n}")
    return g, w, m


def rooms(k: int):
    g = load_grammar(GRAMMARS / "mug-rooms.aggl")
    w = WorldModel()
    w.add_symbol(1, "robot")
    for i in range(k):
        w.add_symbol(2 + i, "floor")
    w.add_link(1, 2, "in")
    for i in range(k - 1):
        w.add_link(2 + i, 3 + i, "door")
    body = " ".join(f"{2 + i}:room" for i in range(k))
    m = parse_mission(f"{{ 1:robot {body} t:table m:mug m->t(in) t->{k + 1}(in) }}", f"rooms-{k}")
    return g, w, m


def bigger_world(extra_rooms: int):
    g, w, m = paper()
    for _ in range(extra_rooms):
        add_modelled_room(w)
    return g, w, m


def tables(n: int):
    g, w, _ = paper()
    body = " ".join(f"t{i}:table m{i}:mug t{i}->2(in) m{i}->t{i}(in)" for i in range(n))
    return g, w, parse_mission(f"{{ 1:robot 2:room 1->2(in) {body} }}", f"tables-{n}")


def every_room(k: int):
    g, w, _ = rooms(k)
    body = " ".join(f"{2 + i}:room t{i}:table m{i}:mug t{i}->{2 + i}(in) m{i}->t{i}(in)" for i in range(k))
    return g, w, parse_mission(f"{{ 1:robot {body} }}", f"every-room-{k}")


def world_of(symbols: int):
    """The paper's mission in a world of about ``symbols`` symbols."""
    return bigger_world(max(0, (symbols - 2) // 5))


FAMILIES = {
    "rooms": ((1, 2, 3, 4, 5, 6), rooms),
    "tables": ((1, 2, 3, 4, 5), tables),
    "every-room": ((1, 2, 3, 4), every_room),
    "unknowns": ((8, 32, 64, 128), obstacles),
    "world": ((500, 2000, 10000), world_of),
}
QUICK = {"rooms": (1, 2, 3), "tables": (1, 2), "every-room": (1, 2), "unknowns": (8, 32), "world": (500, 2000)}


def build(family: str, size: int):
    return FAMILIES[family][1](size)


def planning_cases():
    yield "mug (paper)", paper()
    for n in (5, 20):
        yield f"obstacles-{n}", obstacles(n)
    for k in (2, 3, 4):
        yield f"rooms-{k}", rooms(k)
    for s in (10, 40, 100):
        yield f"world+{s} rooms", bigger_world(s)
