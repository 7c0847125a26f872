"""Relaxed-reachability heuristics over an abstraction of states.

Abstraction: every symbol becomes an abstract node labelled by its type,
except the mission's constants, which keep their identity (``#7``).  Facts
are "node N has a symbol of type T" and "a link N1 -label-> N2 exists".
Rules are grounded over abstract nodes (lifted, by joins over the facts
reachable from the start, so only useful groundings exist), with deletions and
negated links ignored: reaching the mission's facts in this relaxation costs
no more than in reality, so ``hmax`` is admissible (used by the optimal
search) and ``hadd`` informative (used by the fast one).  Retyping a
non-constant symbol moves its links from one type node to another, which is
modelled by conditional actions.  Built once per (grammar, mission, start);
per state only a small Dijkstra runs, cached by the abstract state.
"""

from __future__ import annotations

import heapq
from collections import defaultdict
from math import inf

from . import formula as F
from .grammar import ComboRule, Grammar, Mission, Pattern, Rule
from .state import State

Fact = tuple


class RelaxedHeuristic:
    def __init__(self, grammar: Grammar, mission: Mission, initial: State, active_only: bool = True):
        self.grammar = grammar
        self.th = grammar.types
        self.consts = {int(c) for c in mission.constants.values()} & set(initial.types)
        self.fact_id: dict[Fact, int] = {}
        self.actions: list[tuple[list[int], list[int], float]] = []
        self._seen_actions: set = set()
        rules: list[tuple[Rule, float]] = []
        for r in grammar.rules.values():
            if active_only and not r.active:
                continue
            if isinstance(r, ComboRule):
                # A combo's parts are applied together for the combo's cost;
                # costing each part zero keeps the estimate admissible.
                rules += [(grammar.rules[p.rule], 0.0) for p in r.parts]
            else:
                rules.append((r, r.plan_cost))
        # Reachable facts, with join indexes, grown to a fixpoint.
        self.reach: set[Fact] = set()
        self.t_by_label: dict[str, set[str]] = defaultdict(set)
        self.labels_by_type: dict[str, set[str]] = defaultdict(set)
        self.out: dict[tuple[str, str], set[str]] = defaultdict(set)
        self.inc: dict[tuple[str, str], set[str]] = defaultdict(set)
        for f in self.abstract_facts(initial):
            self._add_reach(f)
        retypes = []
        changed = True
        while changed:
            n_before = len(self.reach)
            for r, cost in rules:
                self._ground_rule(r, cost, retypes)
            self._retype_transfers(retypes)
            changed = len(self.reach) != n_before
        self.goal = self._fact(("GOAL",))
        for sigma in self._groundings(mission.pattern, {n: (f"#{c}") for n, c in mission.constants.items()}):
            self.actions.append((self._pattern_facts(mission.pattern, sigma), [self.goal], 0.0))
        self._index()
        self._cache: dict[frozenset, tuple[float, float]] = {}

    # -- facts ----------------------------------------------------------------
    def label(self, sid: int, typ: str) -> str:
        return f"#{sid}" if sid in self.consts else typ

    def abstract_facts(self, state: State) -> set[Fact]:
        types = state.types
        lab = {i: (f"#{i}" if i in self.consts else t) for i, t in types.items()}
        out = {("T", lab[i], t) for i, t in types.items()}
        out |= {("L", lab[s], l, lab[d]) for s, d, l in state.links}
        return out

    def _fact(self, f: Fact) -> int:
        i = self.fact_id.get(f)
        if i is None:
            i = self.fact_id[f] = len(self.fact_id)
        return i

    def _add_reach(self, f: Fact) -> None:
        if f in self.reach:
            return
        self.reach.add(f)
        self._fact(f)
        if f[0] == "T":
            self.t_by_label[f[1]].add(f[2])
            self.labels_by_type[f[2]].add(f[1])
        elif f[0] == "L":
            self.out[(f[1], f[2])].add(f[3])
            self.inc[(f[3], f[2])].add(f[1])

    # -- lifted grounding -------------------------------------------------
    def _order(self, p: Pattern, fixed: set[str]) -> list[tuple[str, tuple | None]]:
        adj = defaultdict(list)
        for l in p.positive:
            adj[l.src].append(l)
            adj[l.dst].append(l)
        order, placed = [], set()
        remaining = list(p.nodes)
        while remaining:
            linked = [n for n in remaining if any((l.src in placed) or (l.dst in placed) for l in adj[n])]
            pool = [n for n in remaining if n in fixed] or linked or remaining
            n = pool[0]
            via = None
            for l in adj[n]:
                if l.src in placed and l.dst == n:
                    via = (l.src, l.label, True)
                    break
                if l.dst in placed and l.src == n:
                    via = (l.dst, l.label, False)
                    break
            order.append((n, via))
            placed.add(n)
            remaining.remove(n)
        return order

    def _groundings(self, p: Pattern, fixed: dict[str, str] | None = None):
        """Assignments node -> (label, type) whose facts are all reachable."""
        fixed = fixed or {}
        order = self._order(p, set(fixed))
        links = p.positive
        th = self.th
        out = []
        sigma: dict[str, tuple[str, str]] = {}

        def rec(i: int):
            if i == len(order):
                out.append(dict(sigma))
                return
            n, via = order[i]
            allowed = th.descendants(p.nodes[n].type)
            if n in fixed:
                labels = {fixed[n]}
            elif via is not None:
                other, label, n_is_dst = via
                ol = sigma[other][0]
                labels = self.out.get((ol, label), ()) if n_is_dst else self.inc.get((ol, label), ())
            else:
                labels = {lb for t in allowed for lb in self.labels_by_type.get(t, ())}
            for lb in labels:
                if lb.startswith("#") and any(v[0] == lb for v in sigma.values()):
                    continue  # a constant is one symbol: injective
                for t in self.t_by_label.get(lb, ()):
                    if t not in allowed:
                        continue
                    sigma[n] = (lb, t)
                    if all(("L", sigma[l.src][0], l.label, sigma[l.dst][0]) in self.reach
                           for l in links if l.src in sigma and l.dst in sigma):
                        rec(i + 1)
                    del sigma[n]

        rec(0)
        return out

    def _pattern_facts(self, p: Pattern, sigma: dict[str, tuple[str, str]]) -> list[int]:
        pre = {self._fact(("T", sigma[n][0], sigma[n][1])) for n in p.nodes}
        pre |= {self._fact(("L", sigma[l.src][0], l.label, sigma[l.dst][0])) for l in p.positive}
        return sorted(pre)

    def _ground_rule(self, r: Rule, cost: float, retypes: list) -> None:
        for sigma in self._groundings(r.lhs):
            key = (r.name, tuple(sorted(sigma.items())))
            if key in self._seen_actions:
                continue
            self._seen_actions.add(key)
            pre = self._pattern_facts(r.lhs, sigma)
            tau: dict[str, tuple[str, str]] = {}
            for n, node in r.rhs.nodes.items():
                if n not in sigma:
                    tau[n] = (node.type, node.type)                      # created
                elif n in r.retyped:
                    lb = sigma[n][0]
                    tau[n] = (lb if lb.startswith("#") else node.type, node.type)
                    if not lb.startswith("#"):
                        retypes.append((pre, sigma[n][1], node.type, cost))
                else:
                    tau[n] = sigma[n]
            adds = {("T", lb, t) for lb, t in tau.values()}
            adds |= {("L", tau[l.src][0], l.label, tau[l.dst][0]) for l in r.rhs.positive}
            if r.effect is not None:
                adds |= self._effect_adds(r, tau)
            for f in adds:
                self._add_reach(f)
            self.actions.append((pre, sorted(self._fact(f) for f in adds), cost))

    def _effect_adds(self, r: Rule, tau: dict) -> set[Fact]:
        qtypes = F.quantified_types(r.effect)
        out = set()
        every = {lb for lbs in self.labels_by_type.values() for lb in lbs}
        for atom, positive in F.link_atoms(r.effect):
            if not positive:
                continue
            ends = []
            for t in (atom.src, atom.dst):
                if t in tau:
                    ends.append({tau[t][0]})
                elif t in qtypes:
                    ends.append({lb for d in self.th.descendants(qtypes[t])
                                 for lb in self.labels_by_type.get(d, ())} | {d for d in
                                self.th.descendants(qtypes[t])})
                else:
                    ends.append(every)
            out |= {("L", a, atom.label, b) for a in ends[0] for b in ends[1]}
        return out

    def _retype_transfers(self, retypes: list) -> None:
        """A retyped (non-constant) symbol keeps its links: from each reachable
        link fact on the old type node, derive the same link on the new one."""
        for pre, old, new, cost in retypes:
            for f in [f for f in self.reach if f[0] == "L" and old in (f[1], f[3])]:
                for derived in (("L", new, f[2], f[3]) if f[1] == old else None,
                                ("L", f[1], f[2], new) if f[3] == old else None):
                    if derived is None:
                        continue
                    key = ("transfer", tuple(pre), f, derived)
                    if key in self._seen_actions:
                        continue
                    self._seen_actions.add(key)
                    self._add_reach(derived)
                    self.actions.append((sorted(set(pre) | {self.fact_id[f]}), [self.fact_id[derived]], cost))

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
        return frozenset(i for i in (fid.get(f) for f in self.abstract_facts(state)) if i is not None)

    def __call__(self, state: State) -> tuple[float, float]:
        """(hmax, hadd) of ``state``; inf when the mission is unreachable even relaxed."""
        facts = self.abstract(state)
        hit = self._cache.get(facts)
        if hit is None:
            hmax = self._solve(facts, max)
            hit = self._cache[facts] = (hmax, hmax if hmax == inf else self._solve(facts, _sum2))
        return hit

    def _solve(self, facts: frozenset[int], combine) -> float:
        cost = {f: 0.0 for f in facts}
        heap = [(0.0, f) for f in facts]
        unsat = list(self.n_pre)
        acc = [0.0] * len(self.actions)
        actions = self.actions
        goal = self.goal

        def fire(ai: int, base: float):
            _, add, c0 = actions[ai]
            c = base + c0
            for e in add:
                if c < cost.get(e, inf):
                    cost[e] = c
                    heapq.heappush(heap, (c, e))

        for ai in self.free:
            fire(ai, 0.0)
        done = set()
        pre_of = self.pre_of
        while heap:
            c, f = heapq.heappop(heap)
            if f in done:
                continue
            done.add(f)
            if f == goal:
                return c
            for ai in pre_of[f]:
                acc[ai] = combine(acc[ai], c)
                unsat[ai] -= 1
                if unsat[ai] == 0:
                    fire(ai, acc[ai])
        return inf


def _sum2(a: float, b: float) -> float:
    return a + b
