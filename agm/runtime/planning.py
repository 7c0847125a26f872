"""Planning and verification for the loop, shared by the planner service and
the executive's in-process fallback: library calls in, protocol messages out.
"""

from __future__ import annotations

import threading

from ..aggl import parse_mission
from ..grammar import Grammar, Mission
from ..model import WorldModel
from ..planner import Goal, plan
from ..problem import align_types, check_mission
from .protocol import PlanMsg, PlanStep
from ..state import State
from ..verify import Verifier


def load_mission_text(grammar: Grammar, model: WorldModel, text: str, source: str = "mission") -> Mission:
    """Parse and check a mission against the grammar and the model (raises
    GrammarError / MissionError with the reason)."""
    m = parse_mission(text, source)
    align_types(grammar, model.copy(), m, where=source)
    check_mission(model, m)
    Goal(grammar, m, State.from_model(model))  # unknown types are reported here
    return m


def achieved(grammar: Grammar, mission: Mission, model: WorldModel) -> bool:
    st = State.from_model(model)
    return Goal(grammar, mission, st)(st)


def make_plan(grammar: Grammar, model: WorldModel, mission: Mission, mode: str = "optimal",
              time_limit: float | None = None, cancel: threading.Event | None = None,
              planner: str = "in-process") -> PlanMsg:
    if achieved(grammar, mission, model):
        return PlanMsg(model.version, "solved", [], 0.0, mission_achieved=True, planner=planner)
    res = plan(grammar, model, mission, mode=mode, time_limit=time_limit, cancel=cancel)
    steps = [PlanStep(s.rule, dict(s.params), s.hierarchical) for s in res.steps] if res.solved else []
    return PlanMsg(model.version, res.status.value, steps, res.cost if res.solved else 0.0,
                   mission_achieved=False, message=res.message, planner=planner, seconds=res.seconds)


def verify_proposal(verifier: Verifier, current: WorldModel, proposed: WorldModel,
                    time_limit: float = 1.0) -> tuple[bool, str, list[dict]]:
    res = verifier.verify(current, proposed, time_limit=time_limit)
    return res.valid, res.reason, [s.to_dict() for s in res.steps]
