"""Relaxed-reachability heuristics over a type-level abstraction of states.

A state is abstracted into facts "some symbol of type T exists" and "some link
T1 -label-> T2 exists".  Each rule, grounded over concrete types, becomes a
relaxed action (no deletions, negated links ignored), so reaching the
mission's abstract facts in the relaxation costs no more than in reality:
``hmax`` is admissible (for the optimal search), ``hadd`` is informative (for
the fast one).  Retyping a symbol moves its links to the new type, which is
modelled by conditional actions.  The abstraction is computed once per
(grammar, mission); per state only the cheap fixpoint runs, cached by the
abstract state.
"""

from __future__ import annotations

import heapq
import itertools
from math import inf

from . import formula as F
from .grammar import ComboRule, Grammar, Mission, Pattern, Rule
from .state import State

MAX_GROUNDINGS = 4096


class RelaxedHeuristic:
    def __init__(self, grammar: Grammar, mission: Mission, initial: State, active_only: bool = True):
        self.grammar = grammar
        th = grammar.types
        universe = set(initial.types.values())
        for r in grammar.plain_rules:
            universe.update(n.type for n in r.rhs.nodes.values())
            universe.update(n.type for n in r.lhs.nodes.values() if not th.declared or not
                            any(t in universe for t in th.descendants(n.type)))
        universe.update(n.type for n in mission.pattern.nodes.values())
        self.universe = universe
        self.desc = lambda t: [c for c in th.descendants(t) if c in universe]
        self.fact_id: dict[tuple, int] = {}
        self.actions: list[tuple[list[int], list[int], float]] = []
        rules: list[tuple[Rule, float]] = []
        for r in grammar.rules.values():
            if active_only and not r.active:
                continue
            if isinstance(r, ComboRule):
                # Parts of a combo are applied together for the combo's cost;
                # costing them zero keeps the estimate admissible.
                rules += [(grammar.rules[p.rule], 0.0) for p in r.parts]
            else:
                rules.append((r, r.plan_cost))
        retypes: list[tuple[list[int], str, str, float]] = []
        for r, cost in rules:
            self._ground_rule(r, cost, retypes)
        self._retype_transfers(retypes)
        self.goal = self._fact(("GOAL",))
        for sigma in self._groundings(mission.pattern):
            pre = self._pattern_facts(mission.pattern, sigma)
            self.actions.append((pre, [self.goal], 0.0))
        self._index()
        self._cache: dict[frozenset, tuple[float, float]] = {}

    # -- building the relaxed task -----------------------------------------
    def _fact(self, f: tuple) -> int:
        i = self.fact_id.get(f)
        if i is None:
            i = self.fact_id[f] = len(self.fact_id)
        return i

    def _groundings(self, p: Pattern):
        names = list(p.nodes)
        choices = [self.desc(p.nodes[n].type) or [p.nodes[n].type] for n in names]
        total = 1
        for c in choices:
            total *= len(c)
        if total > MAX_GROUNDINGS:
            return None
        return [dict(zip(names, combo)) for combo in itertools.product(*choices)]

    def _pattern_facts(self, p: Pattern, sigma: dict[str, str]) -> list[int]:
        pre = {self._fact(("T", sigma[n])) for n in p.nodes}
        pre |= {self._fact(("L", sigma[l.src], l.label, sigma[l.dst])) for l in p.positive}
        return sorted(pre)

    def _ground_rule(self, r: Rule, cost: float, retypes: list) -> None:
        groundings = self._groundings(r.lhs)
        if groundings is None:  # too many: one action with no precondition adding everything
            groundings, loose = [self._any_types(r.lhs)], True
        else:
            loose = False
        for sigma in groundings:
            pre = [] if loose else self._pattern_facts(r.lhs, sigma)
            tau = {n: (r.rhs.nodes[n].type if n in r.rhs.nodes and (n not in sigma or n in r.retyped)
                       else sigma[n]) for n in r.rhs.nodes}
            add = set(self._pattern_facts(r.rhs, tau))
            if r.effect is not None:
                add |= self._effect_adds(r, tau)
            self.actions.append((pre, sorted(add), cost))
            for n, new_type in r.retyped.items():
                retypes.append((pre, sigma[n], new_type, cost))

    def _any_types(self, p: Pattern) -> dict[str, str]:
        return {n: node.type for n, node in p.nodes.items()}

    def _effect_adds(self, r: Rule, tau: dict[str, str]) -> set[int]:
        qtypes = F.quantified_types(r.effect)
        out = set()
        for atom, positive in F.link_atoms(r.effect):
            if not positive:
                continue
            ends = []
            for t in (atom.src, atom.dst):
                if t in tau:
                    ends.append([tau[t]])
                elif t in qtypes:
                    ends.append(self.desc(qtypes[t]))
                else:
                    ends.append(sorted(self.universe))
            for a in ends[0]:
                for b in ends[1]:
                    out.add(self._fact(("L", a, atom.label, b)))
        return out

    def _retype_transfers(self, retypes: list) -> None:
        """A retyped symbol keeps its links: from each link fact touching the
        old type, a conditional action derives the same link on the new type."""
        if not retypes:
            return
        done = set()
        changed = True
        while changed:
            changed = False
            link_facts = [f for f in list(self.fact_id) if f[0] == "L"]
            for pre, old, new, cost in retypes:
                for f in link_facts:
                    _, a, label, b = f
                    for derived in ((new if a == old else None, b), (a, new if b == old else None)):
                        if None in derived:
                            continue
                        key = (tuple(pre), f, derived)
                        if key in done:
                            continue
                        done.add(key)
                        before = len(self.fact_id)
                        g = self._fact(("L", derived[0], label, derived[1]))
                        changed |= len(self.fact_id) != before
                        self.actions.append((sorted(set(pre) | {self.fact_id[f]}), [g], cost))

    def _index(self) -> None:
        n = len(self.fact_id)
        self.pre_of: list[list[int]] = [[] for _ in range(n)]
        self.n_pre = []
        self.free = []
        for ai, (pre, add, cost) in enumerate(self.actions):
            self.n_pre.append(len(pre))
            for f in pre:
                self.pre_of[f].append(ai)
            if not pre:
                self.free.append(ai)

    # -- evaluation ---------------------------------------------------------
    def abstract(self, state: State) -> frozenset[int]:
        fid = self.fact_id
        types = state.types
        out = {fid[k] for k in (("T", t) for t in set(types.values())) if k in fid}
        for s, d, l in state.links:
            i = fid.get(("L", types[s], l, types[d]))
            if i is not None:
                out.add(i)
        return frozenset(out)

    def __call__(self, state: State) -> tuple[float, float]:
        """(hmax, hadd) of ``state``; inf when the mission is unreachable even relaxed."""
        facts = self.abstract(state)
        hit = self._cache.get(facts)
        if hit is None:
            hit = self._cache[facts] = (self._solve(facts, max), self._solve(facts, _sum2))
        return hit

    def _solve(self, facts: frozenset[int], combine) -> float:
        cost = {f: 0.0 for f in facts}
        heap = [(0.0, f) for f in facts]
        unsat = list(self.n_pre)
        acc = [0.0] * len(self.actions)
        actions = self.actions
        goal = self.goal

        def fire(ai: int, base: float):
            for e in actions[ai][1]:
                c = base + actions[ai][2]
                if c < cost.get(e, inf):
                    cost[e] = c
                    heapq.heappush(heap, (c, e))

        for ai in self.free:
            fire(ai, 0.0)
        done = set()
        while heap:
            c, f = heapq.heappop(heap)
            if f in done:
                continue
            done.add(f)
            if f == goal:
                return c
            for ai in self.pre_of[f]:
                acc[ai] = combine(acc[ai], c)
                unsat[ai] -= 1
                if unsat[ai] == 0:
                    fire(ai, acc[ai])
        return inf


def _sum2(a: float, b: float) -> float:
    return a + b
