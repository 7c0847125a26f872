"""Planning and verification for the loop, shared by the planner service and
the executive's in-process fallback: library calls in, protocol messages out.

A request poses its mission once (``pose_mission``: parse, align types, check
constants, build the Goal on the model's State) and reuses the State and Goal
for the achievement test and the search.
"""

from __future__ import annotations

import threading

from ..aggl import parse_mission
from ..grammar import Grammar, Mission
from ..mission import Goal, check_constants
from ..model import WorldModel
from ..planner import plan
from ..plans import Status
from ..problem import align_types
from ..state import State
from ..verify import Verifier, VerifyResult
from .protocol import PlanMsg


def load_mission_text(grammar: Grammar, model: WorldModel, text: str, source: str = "mission") -> Mission:
    """Parse and check a mission against the grammar and the model (raises
    GrammarError / MissionError with the reason)."""
    return pose_mission(grammar, model, text, source)[1].mission


def pose_mission(grammar: Grammar, model: WorldModel, text: str,
                 source: str = "mission") -> tuple[State, Goal]:
    """The model's State and the mission posed on it (raises GrammarError /
    MissionError with the reason)."""
    m = parse_mission(text, source)
    align_types(grammar, model.copy(), m, where=source)
    check_constants(model, m)
    start = State.from_model(model)
    return start, Goal(grammar, m, start)  # unknown types are reported here


def achieved(grammar: Grammar, mission: Mission, model: WorldModel) -> bool:
    st = State.from_model(model)
    return Goal(grammar, mission, st)(st)


def make_plan(grammar: Grammar, model: WorldModel, mission: Mission | Goal, mode: str = "optimal",
              time_limit: float | None = None, cancel: threading.Event | None = None,
              planner: str = "in-process", start: State | None = None) -> PlanMsg:
    """Plan ``mission`` from ``model`` (``start``: its State, when the caller
    already built it, with ``mission`` posed on it)."""
    start = start if start is not None else State.from_model(model)
    goal = mission if isinstance(mission, Goal) else Goal(grammar, mission, start)
    if goal(start):
        return PlanMsg(Status.SOLVED, model_version=model.version, mission_achieved=True, planner=planner)
    res = plan(grammar, start, goal, mode=mode, time_limit=time_limit, cancel=cancel)
    return PlanMsg.of(res, model.version, planner)


def verify_proposal(verifier: Verifier, current: WorldModel | State, proposed: WorldModel,
                    time_limit: float = 1.0) -> VerifyResult:
    return verifier.verify(current, proposed, time_limit=time_limit)
