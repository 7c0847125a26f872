"""Actions as data: what every encoder produces and the writer renders."""

from __future__ import annotations

from dataclasses import dataclass

from .conditions import Condition
from .task import ActionInfo


@dataclass
class Body:
    """A rule's parameters ((grammar variable, PDDL variable) pairs, in
    order), preconditions and effects."""
    params: list[tuple[str, str]]
    pre: list[Condition]
    eff: list[Condition]


@dataclass
class Action:
    name: str
    info: ActionInfo        # how the plan maps back (agm.pddl.task)
    params: list[tuple[str, str]]
    pre: list[Condition]
    eff: list[Condition]
    cost: float             # plan cost; 0 for the free steps of combos and the mission
