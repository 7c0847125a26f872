"""Injective matching of graph patterns into states, and formula evaluation.

A pattern is compiled once into a ``Matcher``: an order of its variables in
which each variable after the first is reached through a link from one already
bound, so candidates come from the link index instead of a scan of the world.
"""

from __future__ import annotations

from typing import Iterator

from . import formula as F
from .grammar import Pattern, TypeHierarchy
from .state import State

Binding = dict[str, int]


class Matcher:
    def __init__(self, pattern: Pattern, types: TypeHierarchy, fixed_vars: frozenset[str] = frozenset(),
                 precondition: F.Formula | None = None):
        self.pattern = pattern
        self.hierarchy = types
        self.precondition = precondition
        self.allowed = {n: types.descendants(p.type) for n, p in pattern.nodes.items()}
        self.negative = [(l.src, l.dst, l.label) for l in pattern.negative]
        self._plans: dict[frozenset[str], list] = {}
        # How many symbols each distinct allowed-type set needs: a cheap test
        # that spares hopeless searches over symmetric candidates.
        need: dict[frozenset[str], int] = {}
        for n in pattern.nodes:
            need[self.allowed[n]] = need.get(self.allowed[n], 0) + 1
        self.need = [(a, k) for a, k in need.items() if k > 1]
        self.steps = self._plan(frozenset(fixed_vars))

    def _plan(self, fixed_vars: frozenset[str]) -> list:
        """Match order and per-variable checks, for a given set of pre-bound variables."""
        plan = self._plans.get(fixed_vars)
        if plan is not None:
            return plan
        nodes = self.pattern.nodes
        adj: dict[str, list] = {n: [] for n in nodes}
        for l in self.pattern.positive:
            adj[l.src].append(l)
            if l.dst != l.src:
                adj[l.dst].append(l)
        # Order: fixed variables first, then grow along links, most-linked first.
        order: list[str] = [n for n in nodes if n in fixed_vars]
        placed = set(order)
        while len(order) < len(nodes):
            frontier = [n for n in nodes if n not in placed and
                        any((l.src in placed or l.dst in placed) for l in adj[n])]
            pool = frontier or [n for n in nodes if n not in placed]
            nxt = max(pool, key=lambda n: (sum(1 for l in adj[n] if l.src in placed or l.dst in placed),
                                           len(adj[n])))
            order.append(nxt)
            placed.add(nxt)
        steps = []
        seen: set[str] = set()
        for n in order:
            via = None
            checks = []
            for l in adj[n]:
                other = l.dst if l.src == n else l.src
                if other == n:
                    checks.append((l.src, l.dst, l.label))
                elif other in seen:
                    if via is None:
                        via = (other, l.label, l.src == other)  # (bound var, label, n is dst)
                    else:
                        checks.append((l.src, l.dst, l.label))
            negs = [k for k in self.negative if n in k[:2] and all(v in seen or v == n for v in k[:2])]
            steps.append((n, via, checks, negs))
            seen.add(n)
        self._plans[fixed_vars] = steps
        return steps

    def matches(self, state: State, fixed: Binding | None = None) -> Iterator[Binding]:
        """Yield every injective binding of the pattern into ``state``
        (extending ``fixed``, whose variables outside the pattern are ignored)."""
        fixed = {n: v for n, v in (fixed or {}).items() if n in self.allowed}
        for n, v in fixed.items():
            if state.types.get(v) not in self.allowed[n]:
                return
        if len(set(fixed.values())) != len(fixed):
            return
        if self.need:
            by_type = state.by_type
            for allowed, k in self.need:
                if sum(len(by_type.get(t, ())) for t in allowed) < k:
                    return
        steps = self._plan(frozenset(fixed))
        binding: Binding = {}
        used: set[int] = set()
        types = state.types
        links = state.links
        last = len(steps)
        pre = self.precondition
        hierarchy = self.hierarchy
        allowed_of = self.allowed

        def rec(i: int):
            if i == last:
                if pre is None or holds(pre, state, binding, hierarchy):
                    yield dict(binding)
                return
            n, via, checks, negs = steps[i]
            allowed = allowed_of[n]
            if via is not None:
                other, label, n_is_dst = via
                cands = (state.out if n_is_dst else state.inc).get((binding[other], label), ())
                if n in fixed:
                    cands = (fixed[n],) if fixed[n] in cands else ()
            elif n in fixed:
                cands = (fixed[n],)
            else:
                by_type = state.by_type
                cands = [c for t in allowed for c in by_type.get(t, ())]
            for c in cands:
                if c in used or types.get(c) not in allowed:
                    continue
                binding[n] = c
                ok = True
                for s, d, l in checks:
                    if (binding[s], binding[d], l) not in links:
                        ok = False
                        break
                if ok:
                    for s, d, l in negs:
                        if (binding[s], binding[d], l) in links:
                            ok = False
                            break
                if ok:
                    used.add(c)
                    yield from rec(i + 1)
                    used.discard(c)
                del binding[n]

        yield from rec(0)

    def first(self, state: State, fixed: Binding | None = None) -> Binding | None:
        return next(self.matches(state, fixed), None)


def _term(t: str, binding: Binding) -> int | None:
    v = binding.get(t)
    if v is not None:
        return v
    try:
        return int(t)
    except ValueError:
        return None


def _domain(state: State, typ: str, hierarchy: TypeHierarchy) -> list[int]:
    allowed = hierarchy.descendants(typ)
    return [i for t in allowed for i in state.by_type.get(t, ())]


def holds(f: F.Formula, state: State, binding: Binding, hierarchy: TypeHierarchy) -> bool:
    """Evaluate a precondition in ``state`` under ``binding``."""
    if isinstance(f, F.LinkAtom):
        s, d = _term(f.src, binding), _term(f.dst, binding)
        return s is not None and d is not None and (s, d, f.label) in state.links
    if isinstance(f, F.Eq):
        return _term(f.a, binding) == _term(f.b, binding)
    if isinstance(f, F.Not):
        return not holds(f.arg, state, binding, hierarchy)
    if isinstance(f, F.And):
        return all(holds(a, state, binding, hierarchy) for a in f.args)
    if isinstance(f, F.Or):
        return any(holds(a, state, binding, hierarchy) for a in f.args)
    if isinstance(f, (F.Forall, F.Exists)):
        want_all = isinstance(f, F.Forall)
        for b in _quantify(f.vars, state, binding, hierarchy):
            if holds(f.body, state, b, hierarchy) != want_all:
                return not want_all
        return want_all
    if isinstance(f, F.When):  # as a condition: cond implies effect
        return (not holds(f.cond, state, binding, hierarchy)) or holds(f.effect, state, binding, hierarchy)
    raise TypeError(f)


def _quantify(vars_, state, binding, hierarchy):
    if not vars_:
        yield binding
        return
    (name, typ), rest = vars_[0], vars_[1:]
    for sym in _domain(state, typ, hierarchy):
        b = dict(binding)
        b[name] = sym
        yield from _quantify(rest, state, b, hierarchy)


def effect_changes(f: F.Formula, state: State, binding: Binding, hierarchy: TypeHierarchy,
                   adds: set, dels: set) -> None:
    """Collect the link additions and deletions an effect makes, evaluating its
    conditions in ``state`` (the state before the rule), as PDDL does."""
    if isinstance(f, F.LinkAtom):
        s, d = _term(f.src, binding), _term(f.dst, binding)
        if s is not None and d is not None:
            adds.add((s, d, f.label))
    elif isinstance(f, F.Not):
        a = f.arg
        if not isinstance(a, F.LinkAtom):
            raise ValueError(f"effects can only negate link atoms, found {F.to_text(f)}")
        s, d = _term(a.src, binding), _term(a.dst, binding)
        if s is not None and d is not None:
            dels.add((s, d, a.label))
    elif isinstance(f, F.And):
        for a in f.args:
            effect_changes(a, state, binding, hierarchy, adds, dels)
    elif isinstance(f, F.Forall):
        for b in _quantify(f.vars, state, binding, hierarchy):
            effect_changes(f.body, state, b, hierarchy, adds, dels)
    elif isinstance(f, F.When):
        if holds(f.cond, state, binding, hierarchy):
            effect_changes(f.effect, state, binding, hierarchy, adds, dels)
    elif isinstance(f, F.Eq):
        raise ValueError(f"'=' cannot be an effect: {F.to_text(f)}")
    else:
        raise ValueError(f"'{type(f).__name__.lower()}' cannot be an effect: {F.to_text(f)}")
