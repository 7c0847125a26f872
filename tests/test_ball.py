"""The introduction's example (Manso et al. 2015, Figures 3 and 6): a robot that must
touch the ball a person holds.  grammars/phenomena/ball.aggl, the simulated agents of
services/agents/ball.py, and the stack of configs/ball.toml run as real processes over
real Zenoh until the mission is achieved (docs/phenomena.md)."""

from __future__ import annotations

import math

import pytest
from harness import PHENOMENA as PH
from harness import ROOT, Stack

from agm.aggl import load_grammar, load_mission
from agm.planner import plan
from agm.rewrite import Engine
from agm.runtime.agent import apply_step_to_model
from agm.runtime.journal import Journal
from agm.runtime.settings import load_settings
from agm.worldio import load_world
from agm_services.agents.ball import KINDS, ArmAgent, EyesAgent
from agm_services.agents.paper import make_agent

CONFIG = ROOT / "configs" / "ball.toml"


def agents(**settings):
    """The eyes and the arm of configs/ball.toml (not started: act() alone)."""
    engine = Engine(load_grammar(PH / "ball.aggl"))
    comps = {c["name"]: c for c in load_settings(CONFIG).components}
    eyes = make_agent(EyesAgent, engine, "ball", "eyes", {}, {**comps["eyes"], **settings})
    eyes.on_start()
    return eyes, make_agent(ArmAgent, engine, "ball", "arm", {}, comps["arm"])


def test_the_eyes_look_for_the_ball_in_the_hand_of_the_person_they_found():
    g, w = load_grammar(PH / "ball.aggl"), load_world(PH / "ball-world.xml")
    steps = plan(g, w, load_mission(PH / "ball-mission.aggt")).steps
    assert [s.rule for s in steps] == ["findPerson", "findBallInHand", "approachBall", "touchBall"]
    eyes, _ = agents()
    with_person = eyes.act(w, steps[0])
    person = with_person.symbols[2].attributes
    assert math.dist((float(person["x"]), float(person["y"])), eyes.person) < 0.05
    with_ball = eyes.act(with_person, steps[1])
    assert (2, 3, "holds") in with_ball.links and set(with_ball.symbols[3].attributes) == {"x", "y", "z"}
    # a person modelled a metre from where they stand: their hand is not where the ball is
    wrong = with_person.copy()
    wrong.symbols[2].attributes["x"] = f"{eyes.person[0] + 1.0:.4f}"
    assert eyes.act(wrong, steps[1]) is None


def test_the_arm_touches_only_a_ball_within_reach():
    g, w = load_grammar(PH / "ball.aggl"), load_world(PH / "ball-world.xml")
    engine, model = Engine(g), w
    steps = plan(g, w, load_mission(PH / "ball-mission.aggt")).steps
    for s in steps[:3]:                      # the robot still at the origin: approachBall's link, not its drive
        model = apply_step_to_model(engine, model, s)
    model.symbols[3].attributes.update({"x": "2.0", "y": "1.0", "z": "1.1"})
    _, arm = agents()
    assert arm.act(model, steps[3]) is None                       # 2.2 m away
    model.symbols[1].attributes.update({"x": "1.6", "y": "1.0"})
    touched = arm.act(model, steps[3])
    assert float(touched.links[(1, 3, "touches")].attributes["distance"]) == pytest.approx(math.hypot(0.4, 0.1),
                                                                                           abs=1e-4)


def test_every_agent_of_the_config_is_a_ball_agent_kind():
    kinds = {c["name"]: c.get("kind") for c in load_settings(CONFIG).components if c["role"] == "agent"}
    assert kinds == {"eyes": "ball_eyes", "base": "ball_base", "arm": "ball_arm"}
    assert set(kinds.values()) <= set(KINDS)


zenoh = pytest.importorskip("zenoh")


def test_the_stack_touches_the_ball_the_person_holds(tmp_path):
    """configs/ball.toml as ``agm up`` runs it (on a free port, a fresh state directory),
    each component its own process: the eyes find the person and the ball, the base drives
    within reach, the arm touches it."""
    eyes = next(c for c in load_settings(CONFIG).components if c["name"] == "eyes")
    true_ball = (eyes["person"][0] + eyes["hand"][0], eyes["person"][1] + eyes["hand"][1], eyes["hand"][2])
    with Stack(tmp_path, "ball", settings=CONFIG) as st:
        poses: list[dict] = []
        st.subscribe(st.keys.model_attributes, lambda s: poses.append(s.payload.to_bytes()))
        st.achieved(timeout=60)
        # From the executive's journal, not from its events: the first changes are accepted
        # within milliseconds of start, before this test's session may have subscribed.
        accepted = [(r["detail"]["agent"], r["detail"]["rules"])
                    for r in Journal(st.state_dir / "executive").history() if r["kind"] == "proposal"]
        assert accepted == [("eyes", ["findPerson"]), ("eyes", ["findBallInHand"]), ("base", ["approachBall"]),
                            ("arm", ["touchBall"])], accepted
        m = st.model()
        assert m.version == 4 and {(2, 3, "holds"), (1, 3, "near"), (1, 3, "touches")} <= set(m.links)
        robot, ball = m.symbols[1].attributes, m.symbols[3].attributes
        at = (float(robot["x"]), float(robot["y"]))
        # against the room as the settings built it: the ball measured within 5 cm, the robot
        # stopped at the standoff from the real ball, the touch within the arm's reach
        assert math.dist([float(ball[k]) for k in "xyz"], true_ball) < 0.05
        assert abs(math.dist(at, true_ball[:2]) - 0.45) < 0.05
        assert float(m.links[(1, 3, "touches")].attributes["distance"]) <= 0.7
        assert len(poses) >= 2               # the base's pose updates while it drove
