"""The paper's agents' geometry: what each makes of perception's primitives.
(They act on the real body and perception in tests/test_demo.py.)"""

from __future__ import annotations

import math

import pytest
from conftest import GRAMMARS

from agm.aggl import load_grammar
from agm.model import WorldModel
from agm.rewrite import Engine
from agm.runtime.messages.percept import Obstacle, Wall
from agm_services.agents.distance import facing_wall, room_extent, wall_attributes
from agm_services.agents.paper import make_agent
from agm_services.agents.unknown import UnknownAgent, could_be_table, known, merge_obstacles
from agm_services.agents.yaw import room_yaw

SIM_GRAMMAR = str(GRAMMARS / "mug-sim.aggl")


def wall(angle: float, dist: float, points: int = 1000) -> Wall:
    """A wall whose normal (towards the origin) points at ``angle``, ``dist`` from the origin."""
    n = (math.cos(angle), math.sin(angle), 0.0)
    return Wall(n, dist, (0, 0), (1, 0), 2.5, points, 0.001)


@pytest.mark.parametrize("yaw", [0.0, 0.3, -0.7, 0.78])
def test_room_yaw_is_the_walls_normal_modulo_90_degrees(yaw):
    walls = [wall(yaw + k * math.pi / 2 + 0.01 * (-1) ** k, 2.0, 1000 + k) for k in range(4)]
    got = room_yaw(walls)
    off = (got - yaw + math.pi / 4) % (math.pi / 2) - math.pi / 4
    assert abs(off) < 0.011
    assert room_yaw([]) is None


def test_the_wall_looked_at_faces_back_along_the_gaze():
    walls = [wall(math.pi, 3.0), wall(-math.pi / 2, 2.0), wall(0.0, 2.5)]
    # Looking along +x, the wall ahead has its normal pointing back, along -x.
    assert facing_wall(walls, 0.0) is walls[0]
    assert facing_wall(walls, math.pi / 2) is walls[1]
    assert facing_wall(walls, math.radians(45)) is None      # nothing within 20 degrees
    a = wall_attributes(Wall((0.0, 2.0, 0.0), 4.0, (0, 0), (1, 0), 2.5, 10, 0.0))
    assert a == {"nx": "0.0000", "ny": "1.0000", "d": "2.0000", "distance": "2.0000"}


def test_room_extent_from_four_walls():
    m = WorldModel(0)
    m.add_symbol(2, "room", {"yaw": "0.0"})
    # A 6 x 4 m room centred at (1, -0.5): walls x = -2, x = 4, y = -2.5, y = 1.5.
    planes = [((1, 0), 2.0), ((-1, 0), 4.0), ((0, 1), 2.5), ((0, -1), 1.5)]
    for k, ((nx, ny), d) in enumerate(planes):
        m.add_symbol(3 + k, "wall", {"nx": str(nx), "ny": str(ny), "d": str(d)})
        m.add_link(2, 3 + k, "wall")
    ext = room_extent(m, 2)
    assert float(ext["width"]) == pytest.approx(6.0) and float(ext["depth"]) == pytest.approx(4.0)
    assert (float(ext["cx"]), float(ext["cy"])) == pytest.approx((1.0, -0.5))
    m.remove_symbol(6)
    assert room_extent(m, 2) == {}


def _obstacle(x, y, r, zmax, points=500, table=-1):
    return Obstacle((x, y), r, 0.0, zmax, points, table, None)


class _Scan:
    def __init__(self, obstacles):
        self.percept = type("P", (), {"obstacles": obstacles})()


def test_obstacles_that_could_be_tables():
    m = WorldModel(0)
    m.add_symbol(3, "wall", {"nx": "-1", "ny": "0", "d": "3"})        # the wall x = 3
    assert could_be_table(m, _obstacle(0, 0, 0.45, 0.78))
    assert not could_be_table(m, _obstacle(0, 0, 0.15, 0.35))          # a litter bin
    assert not could_be_table(m, _obstacle(0, 0, 0.2, 1.7))            # a coat stand
    assert not could_be_table(m, _obstacle(2.6, 0, 0.5, 0.7))          # a radiator against the wall
    # The same table seen from two views is one obstacle: the view with more points wins.
    merged = merge_obstacles([_Scan([_obstacle(1, 1, 0.4, 0.8, 300)]),
                              _Scan([_obstacle(1.1, 1, 0.45, 0.8, 900), _obstacle(-2, 0, 0.3, 0.9)])])
    assert [o.points for o in merged] == [900, 500]
    m.add_symbol(7, "table", {"x": "1.05", "y": "1.0"})
    assert known(m, 1.0, 1.0, ("table",), 0.5) and not known(m, -2, 0, ("table",), 0.5)


def test_agent_settings_are_checked():
    engine = Engine(load_grammar(SIM_GRAMMAR))
    spec = {"mode": "client", "connect": ["tcp/127.0.0.1:1"]}
    with pytest.raises(ValueError, match="prefer_tops: expected a bool"):
        make_agent(UnknownAgent, engine, "r", "unknown", spec, {"prefer_tops": "no"})
    agent = make_agent(UnknownAgent, engine, "r", "unknown", spec, {"prefer_tops": False})
    assert agent.prefer_tops is False and UnknownAgent.prefer_tops is True
    # The paper's grammar lacks the refutations the unknown agent proposes.
    with pytest.raises(ValueError, match="modelNotTable"):
        make_agent(UnknownAgent, Engine(load_grammar(str(GRAMMARS / "mug.aggl"))), "r", "unknown", spec)


def test_the_approach_goes_around_what_is_in_the_way():
    from agm_services.agents.saccade import CLEARANCE, _seg_dist, path
    assert path((0, 0), (3, 0), []) == [(3, 0)]
    assert path((0, 0), (3, 0), [(1.5, 2.0, 0.3)]) == [(3, 0)]          # off the line
    chair = (1.5, 0.1, 0.32)
    way = path((0, 0), (3, 0), [chair])
    assert len(way) == 2 and way[-1] == (3, 0)
    pts = [(0, 0)] + way
    for a, b in zip(pts, pts[1:]):
        assert _seg_dist(chair[:2], a, b) >= chair[2] + CLEARANCE
    assert way[0][1] < 0            # the freer side: the chair stands a little to the left


def test_an_agent_setting_that_the_agent_does_not_take_is_an_error_naming_it():
    """The settings check leaves an agent's own keys to the agent: a typo there is refused too."""
    from agm_services.agents.unknown import UnknownAgent
    eng = Engine(load_grammar(GRAMMARS / "mug-sim.aggl"))
    with pytest.raises(ValueError, match=r"unknown setting 'prefer_top' for a UnknownAgent \(did you mean"):
        make_agent(UnknownAgent, eng, "r", "unknown", {}, {"name": "unknown", "role": "agent", "prefer_top": False})
