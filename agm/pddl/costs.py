"""Action costs.

``rule.plan_cost`` (cost / success).  When every action costs the same the
task is unit-cost (no ``:action-costs``).  Otherwise costs are
``(increase (total-cost) N)`` with integers: all costs are multiplied by
``cost_scale``, the least common multiple of their denominators (exact for
rational costs whose denominators' lcm is at most 10**6; beyond that costs
are rounded to multiples of 1e-6).  Costs reported back are recomputed
exactly from the mapped plan.  Combos need real costs: their begin action
carries the cost, the rest is free.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from fractions import Fraction

from ..grammar import ComboRule, Rule
from .select import Selection

MAX_SCALE = 10 ** 6


@dataclass(frozen=True)
class Costs:
    of: dict[str, float]   # rule or combo -> plan cost
    action_costs: bool     # not unit-cost: (increase (total-cost) N) effects
    scale: int             # PDDL cost = plan cost * scale

    def pddl(self, cost: float) -> int:
        return round(cost * self.scale)


def costs(sel: Selection) -> Costs:
    planning: list[Rule | ComboRule] = [*sel.rules, *sel.combos]
    of = {r.name: r.plan_cost for r in planning}
    values = set(of.values())
    action_costs = len(values) > 1 or bool(sel.combos)
    return Costs(of, action_costs, cost_scale(values) if action_costs else 1)


def cost_scale(values: Iterable[float]) -> int:
    den = 1
    for v in values:
        fr = Fraction(v).limit_denominator(MAX_SCALE)
        den = den * fr.denominator // math.gcd(den, fr.denominator)
        if den > MAX_SCALE:
            return MAX_SCALE
    return den
