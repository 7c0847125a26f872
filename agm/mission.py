"""A mission posed on a world: checked once, then tested on states.

``Goal(grammar, mission, start)`` checks the mission against the grammar and the start state
(constants must be symbols of the world whose type can become the node's; every node type must
be known) and raises ``MissionError`` naming the mission's source otherwise.  The planner, the
PDDL export, Fast Downward's plan check and the runtime's plan requests take a posed ``Goal``,
so a request checks and compiles its mission once.
"""

from __future__ import annotations

from . import formula as F
from .grammar import Grammar, Mission
from .matching import Binding, Matcher
from .model import WorldModel
from .state import State


class MissionError(ValueError):
    """The mission cannot be posed on this world (e.g. a missing constant)."""


class Goal:
    """A mission posed on a start state: test a state for achievement."""

    def __init__(self, grammar: Grammar, mission: Mission, initial: State):
        self.grammar, self.mission = grammar, mission
        consts = mission.constants
        for name, sid in consts.items():
            if sid not in initial.types:
                raise MissionError(f"{mission.source}: mission constant {sid} is not a symbol of the world")
            want = mission.pattern.nodes[name].type
            if not grammar.types.known(want):
                raise MissionError(f"{mission.source}: mission node {name} has unknown type '{want}'")
            have = initial.types[sid]
            if not any(grammar.types.is_a(t, want) for t in retype_closure(grammar, have)):
                raise MissionError(f"{mission.source}: mission constant {sid} is a '{want}', but symbol {sid} "
                                   f"of the world is a '{have}' and no rule can make it one")
        for n in mission.pattern.nodes.values():
            if not grammar.types.known(n.type):
                raise MissionError(f"{mission.source}: mission node '{n.name}' has unknown type '{n.type}'")
        self.fixed = consts
        self.matcher = Matcher(mission.pattern, grammar.types, frozenset(consts), mission.precondition)

    def match(self, state: State) -> Binding | None:
        return self.matcher.first(state, self.fixed)

    def __call__(self, state: State) -> bool:
        return self.match(state) is not None


def pose(grammar: Grammar, mission: Mission | Goal, start: State) -> Goal:
    """``mission`` posed on ``start``, or ``mission`` itself when it is already a Goal."""
    return mission if isinstance(mission, Goal) else Goal(grammar, mission, start)


def check_constants(world: WorldModel, mission: Mission) -> None:
    """Every mission constant is a symbol of ``world`` (before any State is built)."""
    for sid in mission.constants.values():
        if sid not in world.symbols:
            raise MissionError(f"{mission.source}: mission constant {sid} is not a symbol of the world")


def retype_closure(grammar: Grammar, start: str) -> set[str]:
    """Every type a symbol of type ``start`` may get by rules' retyping (RHS
    retypes and effect ``retype``), ``start`` included."""
    th = grammar.types
    edges: list[tuple[str | None, str]] = []  # (LHS type matched, new type); None: anything (effects)
    for r in grammar.plain_rules:
        edges += [(r.lhs.nodes[n].type, t) for n, t in r.retyped.items()]
        if r.effect is not None:
            edges += [(None, rt.type) for rt in F.retypes(r.effect)]
    out, todo = {start}, [start]
    while todo:
        t = todo.pop()
        for old, new in edges:
            if new not in out and (old is None or th.is_a(t, old)):
                out.add(new)
                todo.append(new)
    return out
