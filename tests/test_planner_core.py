"""The planner service's core without Zenoh: plans, errors, and cancellation by newer model
versions (a real search on the rooms grammar, cancelled from another thread)."""

import threading
import time
from pathlib import Path

from conftest import rooms

from agm.aggl import load_grammar
from agm.plans import Status
from agm.problem import load_problem
from agm_services.planner.core import PlannerCore

ROOT = Path(__file__).resolve().parent.parent
GRAMMARS = ROOT / "grammars"


def test_a_plan_request_is_answered_with_the_model_version_and_the_planner():
    p = load_problem(GRAMMARS / "mug.aggl", GRAMMARS / "mug-world.xml")
    p.world.version = 7
    msg = PlannerCore(p.grammar, "planner-a").plan(p.world, (GRAMMARS / "mug-mission.aggt").read_text())
    assert msg.status is Status.SOLVED and len(msg.steps) == 14 and msg.cost > 0
    assert msg.model_version == 7 and msg.planner == "planner-a" and not msg.mission_achieved


def test_a_bad_mission_is_an_error_reply_naming_why():
    p = load_problem(GRAMMARS / "mug.aggl", GRAMMARS / "mug-world.xml")
    core = PlannerCore(p.grammar, "planner")
    assert core.plan(p.world, "{ 999:robot }").status is Status.ERROR
    msg = core.plan(p.world, "{ r:robot x:nosuchtype }")
    assert msg.status is Status.ERROR and "nosuchtype" in msg.message


def test_a_request_for_an_older_version_is_cancelled_without_searching():
    core = PlannerCore(load_grammar(GRAMMARS / "mug-rooms.aggl"), "planner")
    w, mission = rooms(2)
    core.model_seen(5)
    w.version = 4
    msg = core.plan(w, mission)
    assert msg.status is Status.CANCELLED and "v5" in msg.message and msg.steps == []


def test_a_newer_model_cancels_the_search_in_flight():
    core = PlannerCore(load_grammar(GRAMMARS / "mug-rooms.aggl"), "planner")
    w, mission = rooms(6)          # tens of seconds of optimal search
    w.version = 1
    out = {}
    t = threading.Thread(target=lambda: out.setdefault("msg", core.plan(w, mission)))
    t0 = time.monotonic()
    t.start()
    while not core.jobs and time.monotonic() - t0 < 10:
        time.sleep(0.01)
    assert core.jobs, "the search never started"
    core.model_seen(2)
    t.join(timeout=20)
    assert not t.is_alive(), "the search was not cancelled"
    assert out["msg"].status is Status.CANCELLED and core.jobs == {}


def test_a_request_claiming_a_far_future_version_cannot_cancel_later_real_requests():
    """A forged request (unsecured profile) for version 2**62 must not make the planner
    cancel every real request after it."""
    p = load_problem(GRAMMARS / "mug.aggl", GRAMMARS / "mug-world.xml")
    core = PlannerCore(p.grammar, "planner")
    mission = (GRAMMARS / "mug-mission.aggt").read_text()
    core.model_seen(3)                                  # the executive's broadcast
    forged = p.world.copy()
    forged.version = 2**62
    core.plan(forged, mission)
    real = p.world.copy()
    real.version = 4                                    # the executive's next version
    assert core.plan(real, mission).status is Status.SOLVED
    assert core.latest == 4


def test_a_time_limit_that_is_not_a_positive_number_is_an_error_not_an_endless_search():
    p = load_problem(GRAMMARS / "mug.aggl", GRAMMARS / "mug-world.xml")
    core = PlannerCore(p.grammar, "planner")
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        msg = core.plan(p.world, (GRAMMARS / "mug-mission.aggt").read_text(), time_limit=bad)
        assert msg.status is Status.ERROR and "time_limit" in msg.message, bad
