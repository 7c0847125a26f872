"""Injective matching of graph patterns into states, and formula evaluation.

A pattern is compiled once into a ``Matcher``: an order of its variables in
which each variable after the first is reached through a link from one already
bound, so candidates come from the link index instead of a scan of the world.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Iterator, Sequence
from types import CodeType
from typing import Any, Literal

from . import formula as F
from .grammar import Pattern, PatternLink, TypeHierarchy
from .model import LinkKey
from .state import State

Binding = dict[str, int]
# A link between pattern variables: (src, dst, label).
VarLink = tuple[str, str, str]
# One variable of a match order: (variable, (bound variable, label, variable
# is dst) it is reached through or None, links to check, negated links to check).
MatchStep = tuple[str, tuple[str, str, bool] | None, list[VarLink], list[VarLink]]
MatchFn = Callable[[State, Binding], Iterator[Binding]]
# A compiled condition: (state, binding) -> bool.
Condition = Callable[[State, Binding], bool]
# An effect's edit: ("+", link), ("-", link) or ("t", symbol, type).
EffectOp = tuple[Literal["+"], LinkKey] | tuple[Literal["-"], LinkKey] | tuple[Literal["t"], int, str]
# What an effect's ``forall`` sees after the rewrite: (types, ids created or retyped).
After = tuple[dict[int, str], list[int]]
# A compiled effect: (state, binding, ops, after) -> None, appending to ops.
Effect = Callable[[State, Binding, list[EffectOp], After], None]

_CODE_CACHE: dict[str, CodeType] = {}  # generated matcher source -> code object
_NOTHING: Iterator[Binding] = iter(())  # an exhausted iterator: "no match"


COMPILE_AFTER = 24  # matches of one order interpreted before it is compiled to Python code
REORDER_FROM = 64  # symbols: in smaller states the static match order is as good as any


class Matcher:
    def __init__(self, pattern: Pattern, types: TypeHierarchy, fixed_vars: frozenset[str] = frozenset(),
                 precondition: F.Formula | None = None):
        self.pattern = pattern
        self.hierarchy = types
        self.precondition = precondition
        self.allowed = {n: types.descendants(p.type) for n, p in pattern.nodes.items()}
        self.negative = [(l.src, l.dst, l.label) for l in pattern.negative]
        self._plans: dict[tuple[frozenset[str], str | None], list[MatchStep]] = {}
        # How many symbols each distinct allowed-type set needs: a cheap test
        # that spares hopeless searches over symmetric candidates.
        need: dict[frozenset[str], int] = {}
        for n in pattern.nodes:
            need[self.allowed[n]] = need.get(self.allowed[n], 0) + 1
        self.need = [(a, k) for a, k in need.items() if k > 1]
        self.steps = self._plan(frozenset(fixed_vars))
        # Where an unbound match may start: the first of the static order, then the others.
        self.roots = [self.steps[0][0], *(n for n in pattern.nodes if n != self.steps[0][0])] if self.steps else []
        self._code: dict[tuple[frozenset[str], str | None], MatchFn] = {}
        self._runs: dict[tuple[frozenset[str], str | None], int] = {}    # interpreted matches per order
        self._pre_fn: Condition | None = None

    def _plan(self, fixed_vars: frozenset[str], first: str | None = None) -> list[MatchStep]:
        """Match order and per-variable checks, for a given set of pre-bound variables
        (and, when given, the variable to bind first after them)."""
        plan = self._plans.get((fixed_vars, first))
        if plan is not None:
            return plan
        nodes = self.pattern.nodes
        adj: dict[str, list[PatternLink]] = {n: [] for n in nodes}
        for l in self.pattern.positive:
            adj[l.src].append(l)
            if l.dst != l.src:
                adj[l.dst].append(l)
        # Order: fixed variables first, then grow along links, most-linked first.
        order: list[str] = [n for n in nodes if n in fixed_vars]
        if first is not None and first not in fixed_vars:
            order.append(first)
        placed = set(order)
        while len(order) < len(nodes):
            frontier = [n for n in nodes if n not in placed and
                        any((l.src in placed or l.dst in placed) for l in adj[n])]
            pool = frontier or [n for n in nodes if n not in placed]
            nxt = max(pool, key=lambda n: (sum(1 for l in adj[n] if l.src in placed or l.dst in placed),
                                           len(adj[n])))
            order.append(nxt)
            placed.add(nxt)
        steps: list[MatchStep] = []
        seen: set[str] = set()
        for n in order:
            via: tuple[str, str, bool] | None = None
            checks: list[VarLink] = []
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
        self._plans[(fixed_vars, first)] = steps
        return steps

    def matches(self, state: State, fixed: Binding | None = None) -> Iterator[Binding]:
        """Yield every injective binding of the pattern into ``state``
        (extending ``fixed``, whose variables outside the pattern are ignored)."""
        allowed = self.allowed
        if fixed:
            fixed = {n: v for n, v in fixed.items() if n in allowed}
            for n, v in fixed.items():
                if state.types.get(v) not in allowed[n]:
                    return _NOTHING
            if len(set(fixed.values())) != len(fixed):
                return _NOTHING
        else:
            fixed = {}
        if self.need:
            by_type = state.by_type
            for allowed_types, k in self.need:
                if sum(len(by_type.get(t, ())) for t in allowed_types) < k:
                    return _NOTHING
        key = frozenset(fixed)
        # With nothing bound, in a big state, start from the variable with the fewest
        # symbols of its types (the robot, not one of 8,000 walls); ties keep the
        # most-linked order.
        first = None
        if not fixed and len(self.roots) > 1 and len(state.types) > REORDER_FROM:
            bt = state.by_type
            first = min(self.roots, key=lambda n: sum(len(bt.get(t, ())) for t in self.allowed[n]))
            if first == self.roots[0]:
                first = None      # the static order: its code is shared, not compiled again
        fn = self._code.get((key, first))
        if fn is None:
            # Python code for a match order pays off only when it runs often: the
            # first COMPILE_AFTER matches of an order are interpreted (a short
            # search, such as the paper's mission, never compiles at all).
            runs = self._runs[(key, first)] = self._runs.get((key, first), 0) + 1
            if runs <= COMPILE_AFTER:
                return self._matches_rec(state, fixed, self._plan(key, first), self._pre())
            fn = self._code[(key, first)] = self._compile(self._plan(key, first), key)
        return fn(state, fixed)

    def _pre(self) -> Condition | None:
        if self.precondition is not None and self._pre_fn is None:
            self._pre_fn = compile_condition(self.precondition, self.hierarchy)
        return self._pre_fn

    def _compile(self, steps: list[MatchStep], fixed_names: frozenset[str]) -> MatchFn:
        """Python code for one match order: nested loops over the link index,
        with the checks of each variable inlined."""
        pre_fn = self._pre()
        if len(steps) > 18:  # Python caps statically nested blocks at 20
            return lambda state, fixed: self._matches_rec(state, fixed, steps, pre_fn)
        # The generated code's globals: functions, type sets, labels.
        env: dict[str, Any] = {"pre": pre_fn, "_EMPTY": ()}
        var: dict[str, str] = {}
        body: list[str] = []
        uses_out = uses_in = uses_bt = False
        for i, (n, via, checks, negs) in enumerate(steps):
            v = f"v{i}"
            ind = "    " * (i + 1)
            a = f"A{i}"
            env[a] = self.allowed[n]
            if via is not None:
                other, label, n_is_dst = via
                idx = "out" if n_is_dst else "inc"
                uses_out |= n_is_dst
                uses_in |= not n_is_dst
                env[f"K{i}"] = label
                cands = f"{idx}.get(({var[other]}, K{i}), _EMPTY)"
            else:
                cands = None
            if n in fixed_names:
                body.append(f"{ind}for {v} in (fixed[{n!r}],):")
                if cands is not None:
                    body.append(f"{ind}    if {v} not in {cands}: continue")
            elif cands is not None:
                body.append(f"{ind}for {v} in {cands}:")
                body.append(f"{ind}    if types.get({v}) not in {a}: continue")
            else:
                uses_bt = True
                body.append(f"{ind}for {v} in [c for t in {a} for c in bt.get(t, _EMPTY)]:")
            prev = [var[m] for m in var]
            if prev:
                body.append(f"{ind}    if {v} in ({', '.join(prev)},): continue")
            var[n] = v
            for j, (cs, cd, cl) in enumerate(checks):
                env[f"P{i}_{j}"] = cl
                body.append(f"{ind}    if ({var[cs]}, {var[cd]}, P{i}_{j}) not in links: continue")
            for j, (cs, cd, cl) in enumerate(negs):
                env[f"N{i}_{j}"] = cl
                body.append(f"{ind}    if ({var[cs]}, {var[cd]}, N{i}_{j}) in links: continue")
        ind = "    " * (len(steps) + 1)
        items = ", ".join(f"{n!r}: {v}" for n, v in var.items())
        body.append(f"{ind}b = {{{items}}}")
        if pre_fn is None:
            body.append(f"{ind}yield b")
        else:
            body.append(f"{ind}if pre(state, b): yield b")
        head = ["def match(state, fixed):", "    types = state.types", "    links = state.links"]
        if uses_out:
            head.append("    out = state.out")
        if uses_in:
            head.append("    inc = state.inc")
        if uses_bt:
            head.append("    bt = state.by_type")
        if not steps:
            body = ["    b = {}", "    if pre is None or pre(state, b): yield b"]
        src = "\n".join(head + body) + "\n"
        code = _CODE_CACHE.get(src)
        if code is None:
            if len(_CODE_CACHE) > 4096:
                _CODE_CACHE.clear()
            code = _CODE_CACHE[src] = compile(src, "<agm matcher>", "exec")
        exec(code, env)
        match: MatchFn = env["match"]
        return match

    def _matches_rec(self, state: State, fixed: Binding, steps: list[MatchStep],
                     pre_fn: Condition | None) -> Iterator[Binding]:
        binding: Binding = {}
        used: set[int] = set()
        types = state.types
        links = state.links
        last = len(steps)
        allowed_of = self.allowed

        def rec(i: int) -> Iterator[Binding]:
            if i == last:
                if pre_fn is None or pre_fn(state, binding):
                    yield dict(binding)
                return
            n, via, checks, negs = steps[i]
            allowed = allowed_of[n]
            cands: Collection[int]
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

        try:
            yield from rec(0)
        finally:
            # It refers to itself: a cycle, else freed only by the garbage collector, with all it holds.
            rec = None  # type: ignore[assignment]

    def first(self, state: State, fixed: Binding | None = None) -> Binding | None:
        return next(self.matches(state, fixed), None)


def _quantify(vars_: Sequence[tuple[str, str]], state: State, binding: Binding,
              hierarchy: TypeHierarchy) -> Iterator[Binding]:
    if not vars_:
        yield binding
        return
    (name, typ), rest = vars_[0], vars_[1:]
    for sym in _domain_fn(typ, hierarchy)(state):
        b = dict(binding)
        b[name] = sym
        yield from _quantify(rest, state, b, hierarchy)


# -- formulas compiled to closures --------------------------------------------
# Read once, evaluated many times: no walk over the formula tree per state.

def _term_getter(t: str) -> Callable[[Binding], int | None]:
    try:
        n = int(t)
    except ValueError:
        return lambda b: b.get(t)

    def get(b: Binding) -> int:
        v = b.get(t)
        return n if v is None else v
    return get


def _domain_fn(typ: str, hierarchy: TypeHierarchy) -> Callable[[State], list[int]]:
    def dom(state: State) -> list[int]:
        bt = state.by_type
        return [i for t in hierarchy.descendants(typ) for i in bt.get(t, ())]
    return dom


def compile_condition(f: F.Formula, hierarchy: TypeHierarchy) -> Condition:
    """``f`` as a function ``(state, binding) -> bool``."""
    if isinstance(f, F.LinkAtom):
        gs, gd, label = _term_getter(f.src), _term_getter(f.dst), f.label

        def link(state: State, b: Binding) -> bool:
            s, d = gs(b), gd(b)
            return s is not None and d is not None and (s, d, label) in state.links
        return link
    if isinstance(f, F.Eq):
        ga, gb = _term_getter(f.a), _term_getter(f.b)
        return lambda state, b: ga(b) == gb(b)
    if isinstance(f, F.Not):
        inner = compile_condition(f.arg, hierarchy)
        return lambda state, b: not inner(state, b)
    if isinstance(f, F.And):
        parts = [compile_condition(a, hierarchy) for a in f.args]
        if len(parts) == 1:
            return parts[0]
        return lambda state, b: all(p(state, b) for p in parts)
    if isinstance(f, F.Or):
        parts = [compile_condition(a, hierarchy) for a in f.args]
        return lambda state, b: any(p(state, b) for p in parts)
    if isinstance(f, (F.Forall, F.Exists)):
        want_all = isinstance(f, F.Forall)
        body = compile_condition(f.body, hierarchy)
        quant = _quantifier(f.vars, hierarchy)

        def q(state: State, b: Binding) -> bool:
            for b2 in quant(state, b):
                if body(state, b2) != want_all:
                    return not want_all
            return want_all
        return q
    if isinstance(f, F.When):
        cond = compile_condition(f.cond, hierarchy)
        eff = compile_condition(f.effect, hierarchy)
        return lambda state, b: (not cond(state, b)) or eff(state, b)

    raise ValueError(f"{F.to_text(f)} is an effect, not a condition")


def _quantifier(vars_: Sequence[tuple[str, str]],
                hierarchy: TypeHierarchy) -> Callable[[State, Binding], Iterator[Binding]]:
    """A function yielding ``binding`` extended over every value of ``vars_``
    (in ``_quantify``'s order)."""
    doms = [(name, _domain_fn(typ, hierarchy)) for name, typ in vars_]
    if len(doms) == 1:
        name, dom = doms[0]

        def one(state: State, b: Binding) -> Iterator[Binding]:
            b2 = dict(b)
            for sym in dom(state):
                b2[name] = sym
                yield b2
        return one

    def many(state: State, b: Binding) -> Iterator[Binding]:
        yield from _quantify(vars_, state, b, hierarchy)
    return many


def compile_effect(f: F.Formula, hierarchy: TypeHierarchy, domain_after: bool = True) -> Effect:
    """``f`` as a function ``(state, binding, ops, after)`` that appends the
    effect's edits, in the order written, to ``ops``: ``("+", link)``,
    ``("-", link)`` or ``("t", symbol, type)``.

    Conditions (``when``) are read in ``state``, the state before the rule.
    ``forall`` ranges over the symbols after the graph rewrite when
    ``domain_after`` (the original's reading): ``after`` is then ``(types,
    changed)``, the symbols' types after the rewrite and the ids the rewrite
    created or retyped; otherwise over ``state``'s symbols."""
    if isinstance(f, F.LinkAtom):
        gs, gd, label = _term_getter(f.src), _term_getter(f.dst), f.label

        def add(state: State, b: Binding, ops: list[EffectOp], after: After) -> None:
            s, d = gs(b), gd(b)
            if s is not None and d is not None:
                ops.append(("+", (s, d, label)))
        return add
    if isinstance(f, F.Not) and isinstance(f.arg, F.LinkAtom):
        a = f.arg
        gs, gd, label = _term_getter(a.src), _term_getter(a.dst), a.label

        def delete(state: State, b: Binding, ops: list[EffectOp], after: After) -> None:
            s, d = gs(b), gd(b)
            if s is not None and d is not None:
                ops.append(("-", (s, d, label)))
        return delete
    if isinstance(f, F.Retype):
        gv, typ = _term_getter(f.var), f.type

        def retype(state: State, b: Binding, ops: list[EffectOp], after: After) -> None:
            v = gv(b)
            if v is not None:
                ops.append(("t", v, typ))
        return retype
    if isinstance(f, F.And):
        parts = [compile_effect(a, hierarchy, domain_after) for a in f.args]

        def both(state: State, b: Binding, ops: list[EffectOp], after: After) -> None:
            for p in parts:
                p(state, b, ops, after)
        return both
    if isinstance(f, F.Forall):
        fast = _indexed_forall(f, hierarchy, domain_after)
        if fast is not None:
            return fast
        body = compile_effect(f.body, hierarchy, domain_after)
        doms = [(name, _effect_domain(typ, hierarchy, domain_after)) for name, typ in f.vars]

        def every(state: State, b: Binding, ops: list[EffectOp], after: After) -> None:
            def rec(i: int, b2: Binding) -> None:
                if i == len(doms):
                    body(state, b2, ops, after)
                    return
                name, dom = doms[i]
                for sym in dom(state, after):
                    b3 = dict(b2)
                    b3[name] = sym
                    rec(i + 1, b3)
            try:
                rec(0, b)
            finally:
                rec = None  # type: ignore[assignment]   # (a cycle otherwise: see _matches_rec)
        return every
    if isinstance(f, F.When):
        cond = compile_condition(f.cond, hierarchy)
        eff = compile_effect(f.effect, hierarchy, domain_after)

        def when(state: State, b: Binding, ops: list[EffectOp], after: After) -> None:
            if cond(state, b):
                eff(state, b, ops, after)
        return when
    if isinstance(f, F.Not):
        raise ValueError(f"effects can only negate link atoms, found {F.to_text(f)}")
    kind = "'='" if isinstance(f, F.Eq) else f"'{type(f).__name__.lower()}'"
    raise ValueError(f"{kind} cannot be an effect: {F.to_text(f)}")


def _effect_domain(typ: str, hierarchy: TypeHierarchy,
                   domain_after: bool) -> Callable[[State, After], list[int]]:
    """The symbols an effect's ``forall x:typ`` ranges over, in id order."""
    allowed = hierarchy.descendants(typ)

    def before(state: State, after: After) -> list[int]:
        bt = state.by_type
        return sorted(i for t in allowed for i in bt.get(t, ()))

    def after_rewrite(state: State, after: After) -> list[int]:
        types, changed = after
        bt = state.by_type
        out = {i for t in allowed for i in bt.get(t, ()) if types.get(i) in allowed}
        out.update(i for i in changed if types.get(i) in allowed)
        return sorted(out)
    return after_rewrite if domain_after else before


def _indexed_forall(f: F.Forall, hierarchy: TypeHierarchy, domain_after: bool) -> Effect | None:
    """``forall x:T (when (L x t) E)`` (or ``(L t x)``), t not x: only the x
    linked to t in the state before the rule can satisfy the condition, so take
    them from the link index instead of testing every symbol of type T."""
    if len(f.vars) != 1 or not isinstance(f.body, F.When) or not isinstance(f.body.cond, F.LinkAtom):
        return None
    name, typ = f.vars[0]
    c = f.body.cond
    if (c.src == name) == (c.dst == name):
        return None
    x_is_src = c.src == name
    other = _term_getter(c.dst if x_is_src else c.src)
    label = c.label
    eff = compile_effect(f.body.effect, hierarchy, domain_after)
    allowed = hierarchy.descendants(typ)

    def every(state: State, b: Binding, ops: list[EffectOp], after: After) -> None:
        t = other(b)
        if t is None:
            return
        idx = state.inc if x_is_src else state.out
        xs = idx.get((t, label))
        if not xs:
            return
        types = after[0] if domain_after else state.types
        b2 = dict(b)
        for sym in sorted(xs):
            if types.get(sym) in allowed:
                b2[name] = sym
                eff(state, b2, ops, after)
    return every
