"""Rule application: the rewriting semantics of the paper's section 4.1.

A match of the LHS is injective.  LHS-only nodes are deleted with their links,
RHS-only nodes are created with fresh ids, a kept node whose RHS type differs
is retyped, then ``Rule.links_deleted`` are removed and ``Rule.links_created``
added (``agm.grammar`` says what a ``*`` on either side means).  Then the
``effect{}`` is applied, as the original AGM does: its conditions are read in
the state before the rule, its ``forall`` ranges over the symbols after the
rewrite, and its literals apply in the order written (the grammar's
``Semantics`` may choose otherwise).  Effect links that mention a symbol the
rule deleted are dropped.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Collection, Iterator, Set
from typing import NamedTuple

from . import formula as F
from .grammar import ComboRule, Grammar, Rule
from .matching import Binding, EffectOp, Matcher, compile_effect
from .model import GEOMETRIC_LABELS, LinkKey, WorldModel
from .plans import Step
from .state import ORIGIN_DEPTH, Origin, State, StateKey, origin_size


class CompiledRule:
    """A rule with its matcher and the id-level edits it makes."""

    def __init__(self, rule: Rule, grammar: Grammar):
        self.rule = rule
        self.name = rule.name
        self.cost = rule.plan_cost
        self.matcher = Matcher(rule.lhs, grammar.types, precondition=rule.precondition)
        self.created = [(n, rule.rhs.nodes[n].type) for n in rule.created]
        self.deleted = list(rule.deleted)
        self.retyped = list(rule.retyped.items())
        self.links_deleted = rule.links_deleted
        self.links_created = rule.links_created
        self.effect = rule.effect
        sem = rule.semantics
        self._effect_fn = (compile_effect(rule.effect, grammar.types, sem.effect_domain == "after")
                           if rule.effect is not None else None)
        self._deletes_first = sem.effect_order == "deletes_first"
        self._effect_retypes = bool(rule.effect is not None and F.retypes(rule.effect))
        self.activates = frozenset(rule.activates)
        self.context = rule.creation_context
        # What a step must change for this rule to match where it matched nothing before:
        # give a symbol one of its nodes' types, add a link of a label its left-hand side
        # needs, or remove one of a label it forbids.  A precondition may read anything.
        lhs = rule.lhs
        self._wakes = (frozenset().union(*self.matcher.allowed.values()),
                       frozenset(l.label for l in lhs.positive), frozenset(l.label for l in lhs.negative))
        self._always_wakes = rule.precondition is not None

    def matches(self, state: State, fixed: Binding | None = None) -> Iterator[Binding]:
        return self.matcher.matches(state, fixed)

    def wakes(self, types: Set[str], added: Set[str], removed: Set[str]) -> bool:
        """Whether a step that gave symbols ``types`` and added and removed links of the
        labels ``added`` and ``removed`` may have made a match where there was none."""
        t, pos, neg = self._wakes
        return self._always_wakes or not (t.isdisjoint(types) and pos.isdisjoint(added) and neg.isdisjoint(removed))

    def apply(self, state: State, binding: Binding, new_ids: dict[str, int] | None = None) -> tuple[State, Binding]:
        """Apply to a match; return the new state and the binding completed with
        the ids of created symbols (taken from ``new_ids`` when given)."""
        b = dict(binding)
        nid = state.next_id
        # Types are never mutated once in a State: share the parent's when the
        # rule creates, deletes and retypes nothing.
        same_types = not (self.created or self.deleted or self.retyped or self._effect_retypes)
        types = state.types if same_types else dict(state.types)
        for n, t in self.created:
            if new_ids and n in new_ids:
                i = new_ids[n]
            else:
                i = nid
                nid += 1
            b[n] = i
            types[i] = t
        nid = max(nid, max((b[n] for n, _ in self.created), default=0) + 1)
        for n, t in self.retyped:
            types[b[n]] = t
        # The links are edited as what goes and what comes (the state's own are
        # never copied one by one): the next state, and its heuristic, need only that.
        plinks = state.links
        removed = {k for s, d, l in self.links_deleted if (k := (b[s], b[d], l)) in plinks}
        added: set[LinkKey] = set()
        if self.deleted:
            gone = {b[n] for n in self.deleted}
            for i in gone:
                del types[i]
            removed.update(k for k in plinks if k[0] in gone or k[1] in gone)
        for s, d, l in self.links_created:
            k = (b[s], b[d], l)
            if k in removed:
                removed.discard(k)
            elif k not in plinks:
                added.add(k)
        retyped = None if same_types else [b[n] for n, _ in self.created] + [b[n] for n, _ in self.retyped] + [
            b[n] for n in self.deleted]      # (effect retypes are added below)
        effect_fn = self._effect_fn  # None exactly when self.effect is None
        if effect_fn is not None:
            ops: list[EffectOp] = []
            changed = [b[n] for n, _ in self.created] + [b[n] for n, _ in self.retyped]
            effect_fn(state, b, ops, (types, changed))
            if self._deletes_first:
                ops.sort(key=lambda op: op[0] != "-")
            for op in ops:
                if op[0] == "+":
                    k = op[1]
                    if k[0] in types and k[1] in types:
                        if k in removed:
                            removed.discard(k)
                        elif k not in plinks:
                            added.add(k)
                elif op[0] == "-":
                    k = op[1]
                    if k in added:
                        added.discard(k)
                    elif k in plinks:
                        removed.add(k)
                elif op[1] in types:
                    types[op[1]] = op[2]
                    if retyped is not None:
                        retyped.append(op[1])
        activated = state.activated | self.activates if self.activates else state.activated
        origin = state.origin
        if self.created or (self.deleted and origin):
            origin = dict(origin)
            parent = state.origin
            for n, _ in self.created:
                origin[b[n]] = self.origin_of(n, b, parent)
            for n in self.deleted:
                origin.pop(b[n], None)
        links = plinks.difference(removed).union(added) if removed or added else plinks
        nxt = state.derive(types, links, nid, activated, origin,
                           None if retyped is None else frozenset(retyped), (added, removed))
        return nxt, b

    def origin_of(self, n: str, b: Binding, parent: dict[int, Origin]) -> Origin:
        """Where the symbol created for RHS node ``n`` comes from: "a mug on the
        table found in room 3", not "a mug on some table"; bounded in depth."""
        ctx = [parent.get(b[u], b[u]) for u in self.context[n]]
        while 1 + sum(origin_size(e) for e in ctx if isinstance(e, tuple)) > ORIGIN_DEPTH:
            i = max((i for i, e in enumerate(ctx) if isinstance(e, tuple)),
                    key=lambda i: origin_size(ctx[i]))  # type: ignore[arg-type]
            ctx[i] = b[self.context[n][i]]
        return (self.name, n, tuple(ctx))

    def change(self, state: State, binding: Binding, labels: Collection[str]) -> Change | None:
        """What ``apply`` would change, without building the next state; None
        for a rule with an effect (its change depends on more than the match).
        The links a deleted symbol loses are listed for ``labels`` only."""
        if self._effect_fn is not None:
            return None
        b = dict(binding)
        types, links = state.types, state.links
        nid = state.next_id
        created = []
        for n, t in self.created:
            b[n] = nid
            created.append((nid, t))
            nid += 1
        retyped = [(b[n], types[b[n]], t) for n, t in self.retyped if types[b[n]] != t]
        removed = {k for s, d, l in self.links_deleted if (k := (b[s], b[d], l)) in links}
        deleted = [(b[n], types[b[n]]) for n in self.deleted]
        if deleted:
            out, inc = state.out, state.inc
            for i, _ in deleted:
                for l in labels:
                    removed.update((i, d, l) for d in out.get((i, l), ()))
                    removed.update((s, i, l) for s in inc.get((i, l), ()))
        made = {(b[s], b[d], l) for s, d, l in self.links_created}
        removed -= made
        added = made - links
        origin = {b[n]: self.origin_of(n, b, state.origin) for n, _ in self.created}
        return Change(created, retyped, deleted, removed, added, origin)

    def apply_change(self, state: State, binding: Binding, ch: Change) -> tuple[State, Binding]:
        """``apply`` from the change ``ch`` that ``change`` found (a rule that deletes nothing
        and has no effect): the same state, without matching the edits again."""
        b = dict(binding)
        for (n, _), (i, _) in zip(self.created, ch.created):
            b[n] = i
        types = state.types
        retyped = None
        if ch.created or ch.retyped:
            types = dict(types)
            for i, t in ch.created:
                types[i] = t
            for i, _, t in ch.retyped:
                types[i] = t
            retyped = frozenset([i for i, _ in ch.created] + [i for i, _, _ in ch.retyped])
        plinks = state.links
        links = plinks.difference(ch.removed).union(ch.added) if ch.removed or ch.added else plinks
        activated = state.activated | self.activates if self.activates else state.activated
        origin = state.origin
        if ch.origin:
            origin = {**origin, **ch.origin}
        nid = state.next_id + len(ch.created)
        return state.derive(types, links, nid, activated, origin, retyped, (ch.added, ch.removed)), b


class Change(NamedTuple):
    """A rule application's difference, by symbol id (``CompiledRule.change``)."""
    created: list[tuple[int, str]]         # (id, type)
    retyped: list[tuple[int, str, str]]    # (id, old type, new type): only where it differs
    deleted: list[tuple[int, str]]         # (id, type)
    removed: set[LinkKey]                  # links of the state that go
    added: set[LinkKey]                    # links the state lacks that come
    origin: dict[int, Origin]              # the created symbols' origins


class Move:
    """A rule's match in a state, applied only when asked (``apply``)."""
    __slots__ = ("cr", "state", "match", "cost", "_change")

    def __init__(self, cr: CompiledRule, state: State, match: Binding):
        self.cr, self.state, self.match, self.cost = cr, state, match, cr.cost
        self._change: Change | None = None

    @property
    def size(self) -> int:
        """How many symbols the next state has."""
        return len(self.state.types) + len(self.cr.created) - len(self.cr.deleted)

    def apply(self) -> tuple[Step, State]:
        ch = self._change
        if ch is not None and not self.cr.deleted:   # (a deletion's change lists only some links)
            nxt, b = self.cr.apply_change(self.state, self.match, ch)
        else:
            nxt, b = self.cr.apply(self.state, self.match)
        return Step(self.cr.name, b, self.cr.rule.hierarchical), nxt

    def change(self, labels: Collection[str]) -> Change | None:
        ch = self._change = self.cr.change(self.state, self.match, labels)
        return ch


class Applied(Move):
    """A move already applied (a combo rule's, found by applying its parts)."""
    __slots__ = ("step", "next")

    def __init__(self, step: Step, nxt: State, cost: float):  # (no super().__init__: nothing left to apply)
        self.step, self.next, self.cost = step, nxt, cost

    @property
    def size(self) -> int:
        return len(self.next.types)

    def apply(self) -> tuple[Step, State]:
        return self.step, self.next

    def change(self, labels: Collection[str]) -> Change | None:
        return None  # (already applied: the next state itself is there)


# See grammar_fingerprint: ((name, id, active, plan_cost, needs_activation,
# hierarchical) per rule, id of the type hierarchy, its parents, declared).
Fingerprint = tuple[tuple[tuple[str, int, bool, float, bool, bool], ...], int,
                    tuple[tuple[str, tuple[str, ...]], ...], bool]


def grammar_fingerprint(grammar: Grammar) -> Fingerprint:
    """What compiled structures depend on: the rules (by identity, with the
    fields read at compile time) and the type hierarchy."""
    rules = tuple((n, id(r), r.active, r.plan_cost, r.needs_activation, r.hierarchical)
                  for n, r in grammar.rules.items())
    return (rules,
            id(grammar.types), tuple(grammar.types.parents.items()), grammar.types.declared)


# id(grammar) -> (weakref, fingerprint, engine)
_ENGINES: dict[int, tuple[weakref.ref[Grammar], Fingerprint, Engine]] = {}


class Engine:
    """A grammar ready to rewrite states: compiled rules and combo expansion."""

    def __init__(self, grammar: Grammar):
        self.grammar = grammar
        self.compiled = {r.name: CompiledRule(r, grammar) for r in grammar.plain_rules}
        self.combos = {r.name: r for r in grammar.rules.values() if isinstance(r, ComboRule)}

    @classmethod
    def for_grammar(cls, grammar: Grammar) -> Engine:
        """The engine of ``grammar``, compiled once and reused while the
        grammar's rules and types stay the same."""
        fp = grammar_fingerprint(grammar)
        hit = _ENGINES.get(id(grammar))
        if hit is not None and hit[0]() is grammar and hit[1] == fp:
            return hit[2]
        eng = cls(grammar)
        try:
            ref = weakref.ref(grammar)
        except TypeError:
            return eng
        if len(_ENGINES) > 64:
            for k in [k for k, v in _ENGINES.items() if v[0]() is None] or list(_ENGINES)[:32]:
                _ENGINES.pop(k, None)
        _ENGINES[id(grammar)] = (ref, fp, eng)
        return eng

    def cost_of(self, name: str) -> float:
        return self.grammar.rules[name].plan_cost

    def successors(self, state: State, active_only: bool = True, include_hierarchical: bool = True,
                   useful: Callable[[str, Binding, State], bool] | None = None
                   ) -> Iterator[tuple[Step, State, float]]:
        """Every (step, next state, cost) the grammar allows from ``state``
        (only the rule matches ``useful`` passes, when given)."""
        for s in self.moves(state, active_only, include_hierarchical, useful):
            step, nxt = s.apply()
            yield step, nxt, s.cost

    def moves(self, state: State, active_only: bool = True, include_hierarchical: bool = True,
              useful: Callable[[str, Binding, State], bool] | None = None,
              parent: State | None = None) -> Iterator[Move]:
        """``successors`` with each rule match not yet applied: a search that
        never looks at most of the states it generates need not build them.
        ``parent``: the state ``state`` was derived from by one step, if known; a
        rule that matched nothing there is not matched again unless the step
        changed something it needs (``CompiledRule.wakes``)."""
        asleep = self._asleep(state, parent)
        unmatched: list[str] = []
        for name, cr in self.compiled.items():
            r = cr.rule
            if (active_only and not r.active) or (r.hierarchical and not include_hierarchical):
                continue
            if r.needs_activation and name not in state.activated:
                continue
            if name in asleep:
                unmatched.append(name)
                continue
            found = False
            for m in cr.matches(state):
                found = True
                if useful is not None and not useful(name, m, state):
                    continue
                yield Move(cr, state, m)
            if not found:
                unmatched.append(name)
        state.unmatched = (self, frozenset(unmatched))
        for name, combo in self.combos.items():
            if (active_only and not combo.active) or (combo.hierarchical and not include_hierarchical):
                continue
            if combo.needs_activation and name not in state.activated:
                continue
            for b, nxt in self.combo_applications(combo, state):
                yield Applied(Step(name, b, combo.hierarchical), nxt, combo.plan_cost)

    def _asleep(self, state: State, parent: State | None) -> frozenset[str]:
        """The rules known to match nothing in ``state``: as found there before, or as
        found in ``parent`` and not woken by the step from it."""
        known = state.unmatched
        if known is not None and known[0] is self:
            return known[1]
        was = None if parent is None else parent.unmatched
        if was is None or was[0] is not self or not was[1]:
            return frozenset()
        assert parent is not None
        step = state.step_from(parent)
        if step is None:
            return frozenset()
        retyped, added, removed = step
        types = state.types
        new_types = {types[i] for i in retyped if i in types}
        added_labels, removed_labels = {k[2] for k in added}, {k[2] for k in removed}
        compiled = self.compiled
        return frozenset(n for n in was[1] if not compiled[n].wakes(new_types, added_labels, removed_labels))

    def combo_applications(self, combo: ComboRule, state: State,
                           dedupe: bool = True) -> Iterator[tuple[Binding, State]]:
        """Apply the parts in order, skipping optional ones, with the ``where``
        equalities binding later parts to the symbols of earlier ones.  At
        least one part must apply; the combo's own ``activates`` applies after
        its parts.  ``dedupe`` yields each resulting state once."""
        classes: dict[tuple[str, str], int] = {}
        for i, eq in enumerate(combo.where):
            for ref in eq:
                classes[ref] = i
        seen: set[StateKey | None] = set()

        def rec(k: int, st: State, chosen: dict[int, int], params: dict[str, int],
                applied: int) -> Iterator[tuple[Binding, State]]:
            if k == len(combo.parts):
                if applied:
                    if combo.activates:
                        st = st.with_activated(combo.activates)
                    key = st.key() if dedupe else None
                    if key is None or key not in seen:
                        seen.add(key)
                        yield params, st
                return
            part = combo.parts[k]
            cr = self.compiled[part.rule]
            fixed: Binding = {}
            for var in cr.rule.lhs.nodes:
                c = classes.get((part.alias, var))
                if c is not None and c in chosen:
                    fixed[var] = chosen[c]
            for m in cr.matches(st, fixed):
                nxt, b = cr.apply(st, m)
                ch = dict(chosen)
                for var, sym in b.items():
                    c = classes.get((part.alias, var))
                    if c is not None:
                        if c in ch and ch[c] != sym:
                            break
                        ch[c] = sym
                else:
                    p2 = dict(params)
                    p2.update({f"{part.alias}.{v}": s for v, s in b.items()})
                    yield from rec(k + 1, nxt, ch, p2, applied + 1)
            if part.optional:
                yield from rec(k + 1, st, chosen, params, applied)

        try:
            yield from rec(0, state, {}, {}, 0)
        finally:
            # It refers to itself: a cycle, else freed only by the garbage collector, with all it holds.
            rec = None  # type: ignore[assignment]

    def apply_step(self, state: State, step: Step) -> State:
        """Replay a plan step (e.g. one received over the wire)."""
        if step.rule in self.combos:
            for b, nxt in self.combo_applications(self.combos[step.rule], state, dedupe=False):
                if b == step.params:
                    return nxt
            raise ValueError(f"combo step {step} does not apply")
        cr = self.compiled.get(step.rule)
        if cr is None:
            raise ValueError(f"unknown rule '{step.rule}'")
        lhs_vars = set(cr.rule.lhs.nodes)
        fixed = {k: v for k, v in step.params.items() if k in lhs_vars}
        missing = lhs_vars - set(fixed)
        if missing:
            raise ValueError(f"step {step.rule} does not bind {', '.join(sorted(missing))}")
        m = cr.matcher.first(state, fixed)
        if m is None:
            raise ValueError(f"step {step} does not match the model")
        new_ids = {n: step.params[n] for n, _ in cr.created if n in step.params}
        return cr.apply(state, m, new_ids)[0]


def apply_to_model(engine: Engine, model: WorldModel, step: Step) -> WorldModel:
    """The world model after one rule application, keeping what planning does
    not see: the attributes of kept symbols (retyped ones too) and links, the
    geometric (RT) links and the symbols only they reach."""
    new = engine.apply_step(State.from_model(model), step).to_model(model.version)
    for sid, sym in new.symbols.items():
        if sid in model.symbols:
            sym.attributes.update(model.symbols[sid].attributes)
    for key, link in new.links.items():
        if key in model.links:
            link.attributes.update(model.links[key].attributes)
    planned = model.planning_view()
    for sid, sym in model.symbols.items():
        if sid not in planned.symbols and sid not in new.symbols:
            new.add_symbol(sid, sym.type, sym.attributes)
    for key, link in model.links.items():
        if link.label in GEOMETRIC_LABELS and link.src in new.symbols and link.dst in new.symbols \
                and key not in new.links:
            new.add_link(link.src, link.dst, link.label, link.attributes)
    return new
