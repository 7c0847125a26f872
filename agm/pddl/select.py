"""Which rules the task needs.

Only active rules plan: passive ones are left out (a passive rule still
compiles as a part of a combo that uses it).  Hierarchical rules are ordinary
actions.  **dormant / activates** (``Semantics.dormant = enforced``): a
dormant rule plans only once some applied rule activates it, so a dormant
rule no compiled rule activates is left out.  Inside a combo the parts'
``activates`` apply, and the combo's own after them (as in ``agm.rewrite``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..grammar import ComboRule, Grammar, Mission, Rule, TypeHierarchy
from ..mission import Goal  # raises agm.mission.MissionError for a bad mission
from ..model import WorldModel
from ..state import State
from .errors import UnsupportedFeature


@dataclass(frozen=True)
class Selection:
    grammar: Grammar
    mission: Mission
    start: State
    rules: list[Rule]        # standalone plain rules that plan, in grammar order
    combos: list[ComboRule]
    dormant: frozenset[str]  # selected rules that need activation
    plain: list[Rule]        # rules whose bodies are compiled: standalone or combo parts

    @property
    def types(self) -> TypeHierarchy:
        return self.grammar.types

    @property
    def base_id(self) -> int:
        """The id the first created symbol gets."""
        return self.start.next_id

    @property
    def creating(self) -> dict[str, int]:
        """Creating rule -> symbols it creates per firing."""
        return {r.name: len(r.created) for r in self.plain if r.created}

    @property
    def combo_parts(self) -> set[str]:
        return {p.rule for c in self.combos for p in c.parts}


def select(grammar: Grammar, world: WorldModel | State, mission: Mission) -> Selection:
    start = world if isinstance(world, State) else State.from_model(world)
    Goal(grammar, mission, start)
    active = [r for r in grammar.rules.values() if r.active]
    for r in active:
        _check_cost(r)
    chosen = _activated_closure(grammar, active)
    rules = [r for r in active if r.name in chosen and isinstance(r, Rule)]
    combos = [r for r in active if r.name in chosen and isinstance(r, ComboRule)]
    plain = {r.name: r for r in rules}
    for c in combos:
        for p in c.parts:
            part = grammar.rules.get(p.rule)
            if not isinstance(part, Rule):
                raise UnsupportedFeature(f"combo rule '{c.name}': part '{p.alias}' is not a plain rule")
            plain.setdefault(p.rule, part)
    dormant = frozenset(n for n in chosen if grammar.rules[n].needs_activation)
    return Selection(grammar, mission, start, rules, combos, dormant, list(plain.values()))


def plain_rule(grammar: Grammar, name: str) -> Rule:
    """The plain rule ``name``: the rules whose bodies are compiled (``plain``)
    are, for ``select`` refuses a combo whose part is not."""
    r = grammar.rules[name]
    if not isinstance(r, Rule):
        raise UnsupportedFeature(f"'{name}' is not a plain rule")
    return r


def _check_cost(r: Rule | ComboRule) -> None:
    try:
        c = r.plan_cost
    except ZeroDivisionError:
        raise UnsupportedFeature(f"rule '{r.name}' has success probability 0") from None
    if not math.isfinite(c) or c < 0:
        raise UnsupportedFeature(f"rule '{r.name}' has cost {c}: PDDL action costs must be "
                                 f"finite and non-negative")


def _activated_closure(grammar: Grammar, active: list[Rule | ComboRule]) -> set[str]:
    """The active rules that can plan: those needing no activation, and
    those some rule of the closure activates."""
    chosen = {r.name for r in active if not r.needs_activation}
    while True:
        activated = set()
        for name in chosen:
            r = grammar.rules[name]
            if isinstance(r, ComboRule):
                for p in r.parts:
                    activated |= set(grammar.rules[p.rule].activates)
            activated |= set(r.activates)
        more = {r.name for r in active if r.needs_activation and r.name in activated} - chosen
        if not more:
            return chosen
        chosen |= more
