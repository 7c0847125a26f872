"""Verification: is a proposed model reachable from the current one by the grammar?

Symbols keep their ids across a proposal; ids only in the proposal are
symbols its rules created.  The search first tries *direct* explanations, in
which every rule application moves the model toward the proposal (deletes
only what the proposal lacks, creates only what it has, retypes only to the
proposed type).  Candidate matches are anchored on the symbols that differ, so
the cost is independent of how big the rest of the world is.  Only if that
fails (and no difference is obviously impossible) does a complete search
run, with the time left: the planner's A* toward the proposal itself
(``_exhaustive``: its heuristic is the relaxed cost of what the proposal adds,
its goal the proposal up to the names of created symbols).  When no sequence
exists, the answer names the differences no rule can explain; when the time
limit ends the search first, the answer says so (``timed_out``), never
"invalid".
"""

from __future__ import annotations

import heapq
import itertools
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from itertools import compress, repeat
from operator import attrgetter, eq, itemgetter, ne
from typing import Any

import networkx as nx

from . import collector
from .aggl import parse_mission
from .grammar import Grammar
from .matching import Binding
from .mission import retype_closure
from .model import GEOMETRIC_LABELS, LinkKey, Symbol, WorldModel
from .plans import Status, Step
from .rewrite import CompiledRule, Engine
from .state import State

# (the symbols typed otherwise or on one side only, the links on one side only)
Difference = tuple[frozenset[int], frozenset[LinkKey]]
# A symbol the proposal lacks, as its type is compared.
_GONE = Symbol(-1, "")
# The closest a search came: (differences left, the steps that got there).
Best = tuple[int, tuple[Step, ...]]


@dataclass
class VerifyResult:
    valid: bool
    steps: list[Step] = field(default_factory=list)
    reason: str = ""
    seconds: float = 0.0
    expanded: int = 0
    timed_out: bool = False   # the time limit ended the search: neither valid nor proven invalid
    # When valid: the proposal's structure as a State, its link indexes built where the
    # search built them.  A caller that keeps the proposal as its next current model
    # passes this instead (``verify(result.state, ...)``): nothing is converted or compared.
    state: State | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:  # plain data (JSON): values of mixed types
        return {"valid": self.valid, "steps": [s.to_dict() for s in self.steps], "reason": self.reason,
                "seconds": self.seconds, "timed_out": self.timed_out}


SEARCH_SHARE = 0.85  # of a verification's time limit, the part its searches may use


class Verifier:
    """Verifies proposals against one grammar; build once, call many times."""

    def __init__(self, grammar: Grammar, engine: Engine | None = None, max_depth: int = 64):
        self.grammar = grammar
        self.engine = engine or Engine(grammar)
        self.max_depth = max_depth
        self._last: State | None = None   # the state the last explained proposal reached
        self.rules = [cr for cr in self.engine.compiled.values()]
        # Per rule: the LHS variables whose symbol the rule changes.
        self.anchors: dict[str, list[str]] = {}
        for cr in self.rules:
            r = cr.rule
            vs = set(r.deleted) | set(r.retyped)
            for s, d, _ in r.links_deleted + r.links_created:
                vs |= {v for v in (s, d) if v in r.lhs.nodes}
            self.anchors[cr.name] = sorted(vs)
        # Whether a rule makes geometric links: then a State may hold some, and a proposal
        # is always converted whole (``State.from_model`` leaves them out).
        self._geometric = any(l in GEOMETRIC_LABELS for cr in self.rules for _, _, l in cr.rule.links_created)

    def verify(self, current: WorldModel | State, proposed: WorldModel | State,
               time_limit: float | None = 1.0) -> VerifyResult:
        """Whether ``proposed`` is reachable from ``current``: each a model, or its
        structure as a State (as ``State.from_model`` or a valid result's ``state`` gives)."""
        t0 = time.perf_counter()
        with collector.paused():
            cur = current if isinstance(current, State) else self._state_of(current)
            if isinstance(proposed, State):
                prop, diff = proposed, _difference(cur, proposed)
            else:
                prop, diff = self._proposal(cur, proposed)
            # The searches stop short of the limit: dropping what they built (states, the
            # relaxed task's caches) takes time too, about in proportion to it.
            res = self._verify(cur, prop, diff, t0 + SEARCH_SHARE * time_limit if time_limit else None)
        res.seconds = time.perf_counter() - t0
        return res

    def _proposal(self, cur: State, model: WorldModel) -> tuple[State, Difference]:
        """``model`` as a State, with its difference to ``cur``: found first, from the
        model's own dicts (their stored hashes: no link key is hashed), then laid over
        ``cur``, so that a small change of a big model builds nothing big."""
        links = cur.links.symmetric_difference(model.links)
        if self._geometric or not GEOMETRIC_LABELS.isdisjoint(map(itemgetter(2), links)):
            prop = State.from_model(model)       # geometry to leave out: converted whole
            return prop, _difference(cur, prop)
        syms, ct = model.symbols, cur.types
        ids = list(ct)
        changed = list(compress(ids, map(ne, ct.values(), map(attrgetter("type"), map(syms.get, ids, repeat(_GONE))))))
        gone = [i for i in changed if i not in syms]
        new = [i for i in syms.keys() - ct.keys()] if len(syms) != len(ct) - len(gone) else []
        types = ct
        if changed or new:
            types = dict(ct)
            for i in gone:
                del types[i]
            for i in itertools.chain(changed, new):
                if i in syms:
                    types[i] = syms[i].type
        nid = max(types, default=0) + 1
        prop = State(types, cur.links ^ links if links else cur.links, nid, nid)
        return prop, (frozenset(changed).union(new), frozenset(links))

    def _state_of(self, model: WorldModel) -> State:
        """``model`` as a State: the one the last explained proposal reached (its
        indexes built) when ``model`` has its structure, as the next current model
        usually has; else converted."""
        last = self._last
        if (last is not None and not last.activated and len(model.symbols) == len(last.types)
                and len(model.links) == len(last.links)):
            types = last.types
            syms = model.symbols
            # (compared at C speed, without building the model's types; the links against
            # the model's dict, whose stored hashes spare hashing every link key again)
            if all(map(eq, map(attrgetter("type"), syms.values()), map(types.get, syms))) and \
                    not last.links.symmetric_difference(model.links):
                return self._current(last)
        return State.from_model(model)

    @staticmethod
    def _current(last: State) -> State:
        """A search's last state as a model's (ids counted from its own), its indexes shared."""
        nid = max(last.types, default=0) + 1
        st = State(last.types, last.links, nid, nid)
        st.share_indexes(last)
        return st

    # -- the search ---------------------------------------------------------
    def _verify(self, cur: State, prop: State, difference: Difference, deadline: float | None) -> VerifyResult:
        # ``difference``: the symbols typed otherwise (or on one side only) and the links on
        # one side only; the search updates it per step.
        types0, links0 = difference
        if not types0 and not links0:
            return VerifyResult(True, reason="no structural change", state=cur)
        new_ids = sorted(i for i in types0 if i not in cur.types)
        # Created symbols take the proposal's ids; the counter starts past all of them.
        start = State(cur.types, cur.links, max([cur.next_id, *[i + 1 for i in new_ids]]), cur.base,
                      cur.activated)
        if self._last is not None:
            start.share_indexes(self._last)     # the model the last accepted proposal made
        found, best, expanded = self._search(start, prop, new_ids, (types0, links0), deadline)
        if found is not None:
            assert self._last is not None       # the state ``found`` reached
            return VerifyResult(True, found, expanded=expanded, state=self._current(self._last))
        why = self._explain(cur, prop, best)
        if why.startswith(_NO_SEQUENCE):       # nothing obviously impossible: search completely
            steps, status = self._exhaustive(start, prop, new_ids, deadline)
            if steps is not None:
                return VerifyResult(True, steps, expanded=expanded, state=prop)
            if status is Status.TIMEOUT:
                return VerifyResult(False, reason=f"verification time limit reached before an explanation was "
                                                  f"found or ruled out ({_describe(cur, prop)})",
                                    expanded=expanded, timed_out=True)
            if status is Status.BOUND:
                why = (f"no sequence of rules produces the proposal without adding more than "
                       f"{len(new_ids) + EXTRA_SYMBOLS} symbols on the way; changes: {_describe(cur, prop)}")
        return VerifyResult(False, reason=why, expanded=expanded)

    def _exhaustive(self, start: State, prop: State, new_ids: list[int],
                    deadline: float | None) -> tuple[list[Step] | None, Status]:
        """A* from ``start`` to exactly ``prop`` (created symbols up to renaming),
        on the relaxed cost of the proposal's additions; at most
        ``EXTRA_SYMBOLS`` temporary symbols beyond those the proposal adds."""
        from .heuristic import BuildTimeout, RelaxedHeuristic
        from .planner import bounded

        if deadline is not None and time.perf_counter() > deadline:
            return None, Status.TIMEOUT
        mission = parse_mission(_additions(start, prop, new_ids), "proposal")
        try:
            h = RelaxedHeuristic(self.grammar, mission, start, distinct="auto", deadline=deadline)
        except BuildTimeout:
            return None, Status.TIMEOUT
        res = bounded(self.engine, start, _Exactly(prop, start.base), h, "fast", deadline, None,
                      len(new_ids) + EXTRA_SYMBOLS)
        return (res.steps if res.solved else None), res.status

    def _search(self, start: State, prop: State, new_ids: list[int],
                difference: tuple[frozenset[int], frozenset[LinkKey]], deadline: float | None
                ) -> tuple[list[Step] | None, Best, int]:
        """The direct search (every step toward the proposal)."""
        # Each state is carried with its ``difference`` to the proposal (the start's
        # is given), updated per step from what the step changed, never recounted
        # over the model.  It is also the state's identity (the proposal is fixed),
        # small where the model is big.
        tie = itertools.count()
        types0, links0 = difference
        d0 = len(types0) + len(links0)
        heap: list[tuple[int, int, int, State, tuple[Step, ...], frozenset[int], frozenset[LinkKey]]] = [
            (d0, 0, next(tie), start, (), types0, links0)]
        seen = {_difference_key(start, types0, links0)}
        best: Best = (d0, ())
        expanded = 0
        pt = prop.types
        while heap:
            d, depth, _, st, path, dtypes, dlinks = heapq.heappop(heap)
            if d == 0:
                self._last = st                 # its indexes serve the next verification
                return list(path), best, expanded
            if depth >= self.max_depth:
                continue
            expanded += 1
            if deadline is not None and time.perf_counter() > deadline:
                break
            touched = set(dtypes)
            for a, b, _ in dlinks:
                touched.add(a)
                touched.add(b)
            for step, nxt, retyped, added, removed in self._successors(st, prop, new_ids, touched):
                if deadline is not None and time.perf_counter() > deadline:
                    break     # one expansion may try many id orderings: the limit holds inside it
                nl = dlinks ^ added ^ removed
                nt = dtypes
                if retyped:
                    nt = (dtypes - retyped) | {i for i in retyped if nxt.types.get(i) != pt.get(i)}
                k = _difference_key(nxt, nt, nl)
                if k in seen:
                    continue
                seen.add(k)
                nd = len(nt) + len(nl)
                if nd < best[0]:
                    best = (nd, path + (step,))
                heapq.heappush(heap, (nd, depth + 1, next(tie), nxt, path + (step,), nt, nl))
        return None, best, expanded

    def _successors(self, st: State, prop: State, new_ids: list[int], touched: set[int]
                    ) -> Iterator[tuple[Step, State, frozenset[int], frozenset[LinkKey], frozenset[LinkKey]]]:
        """(step, successor, the symbols whose type it changed, links added, links removed)
        of the steps toward ``prop``; ``touched``: the symbols that differ from it (matches
        are anchored there)."""
        free_ids = [i for i in new_ids if i not in st.types]
        for cr in self.rules:
            if cr.rule.needs_activation and cr.name not in st.activated:
                continue
            for m in self._candidate_matches(cr, st, touched):
                for ids in _id_choices(cr, free_ids, prop, m):
                    nxt, b = cr.apply(st, m, ids)
                    added, removed = map(frozenset, nxt.link_changes(st))   # (as the step says: O(change))
                    if not _moves_toward(prop, cr, b, added, removed):
                        continue
                    yield Step(cr.name, b), nxt, nxt.type_changes(st), added, removed

    def _candidate_matches(self, cr: CompiledRule, st: State, touched: set[int]) -> Iterator[Binding]:
        anchors = self.anchors[cr.name]
        if not anchors or cr.effect is not None:
            yield from cr.matches(st)
            return
        seen: set[tuple[tuple[str, int], ...]] = set()
        for v in anchors:
            for sym in touched:
                if sym not in st.types:
                    continue
                for m in cr.matches(st, {v: sym}):
                    k = tuple(sorted(m.items()))
                    if k not in seen:
                        seen.add(k)
                        yield m

    # -- explanations -------------------------------------------------------
    def _explain(self, cur: State, prop: State, best: Best | None) -> str:
        problems: list[str] = []
        for i, t in prop.types.items():
            if i not in cur.types:
                if not any(t in self._creatable(cr) for cr in self.rules) and not self._retypable_to(t):
                    problems.append(f"symbol {i} ({t}) is new, but no rule creates a '{t}'")
            elif cur.types[i] != t and not self._retypes(cur.types[i], t):
                problems.append(f"symbol {i} changes type {cur.types[i]} -> {t}, but no rule retypes "
                                f"'{cur.types[i]}' into '{t}'")
        for i, t in cur.types.items():
            if i not in prop.types and not any(cr.rule.deleted and any(
                    self.grammar.types.is_a(t, cr.rule.lhs.nodes[n].type) for n in cr.rule.deleted)
                    for cr in self.rules):
                problems.append(f"symbol {i} ({t}) is gone, but no rule deletes a '{t}'")
        def ptype(st: State, i: int) -> str | None:
            return prop.types.get(i) or cur.types.get(i)
        for s, d, l in sorted(prop.links - cur.links):
            if not any(self._link_change(ts, l, td, create=True)
                       for ts in self._types_along(cur, prop, s) for td in self._types_along(cur, prop, d)):
                problems.append(f"link {s}->{d}({l}) is new, but no rule creates a '{l}' link from "
                                f"'{ptype(prop, s)}' to '{ptype(prop, d)}'")
        for s, d, l in sorted(cur.links - prop.links):
            # the link may go while an end has any type rules can give it on the way
            if s in prop.types and d in prop.types and not any(
                    self._link_change(ts, l, td, create=False)
                    for ts in retype_closure(self.grammar, cur.types[s])
                    for td in retype_closure(self.grammar, cur.types[d])):
                problems.append(f"link {s}->{d}({l}) is gone, but no rule deletes a '{l}' link from "
                                f"'{cur.types[s]}' to '{cur.types[d]}'")
        if problems:
            return "; ".join(problems)
        diffs = _describe(cur, prop)
        if best and best[1]:
            partial = ", ".join(s.rule for s in best[1])
            return (f"{_NO_SEQUENCE}; the closest ({partial}) still leaves "
                    f"{best[0]} difference(s); changes: {diffs}")
        return f"{_NO_SEQUENCE}: no rule application matches the changes ({diffs}) in the current model"

    def _creatable(self, cr: CompiledRule) -> set[str]:
        return {t for _, t in cr.created}

    def _retypable_to(self, t: str) -> bool:
        return any(t in cr.rule.retyped.values() for cr in self.rules)

    def _retypes(self, old: str, new: str) -> bool:
        th = self.grammar.types
        for cr in self.rules:
            for n, t in cr.rule.retyped.items():
                if t == new and th.is_a(old, cr.rule.lhs.nodes[n].type):
                    return True
        # Two steps through an intermediate type count too.
        mids = {t for cr in self.rules for n, t in cr.rule.retyped.items()
                if th.is_a(old, cr.rule.lhs.nodes[n].type)}
        return any(cr.rule.retyped.get(n) == new and any(th.is_a(m, cr.rule.lhs.nodes[n].type) for m in mids)
                   for cr in self.rules for n in cr.rule.retyped)

    def _link_change(self, st: str, label: str, dt: str, create: bool) -> bool:
        th = self.grammar.types
        for cr in self.rules:
            r = cr.rule
            if r.effect is not None:
                from .formula import link_atoms
                if any(a.label == label and pos == create for a, pos in link_atoms(r.effect)):
                    return True
            keys = r.links_created if create else r.links_deleted
            for s, d, l in keys:
                if l != label:
                    continue
                ts = r.rhs.nodes[s].type if s in r.rhs.nodes else r.lhs.nodes[s].type
                td = r.rhs.nodes[d].type if d in r.rhs.nodes else r.lhs.nodes[d].type
                if create:
                    if s in r.lhs.nodes and s not in r.retyped:
                        ok_s = th.is_a(st, r.lhs.nodes[s].type)
                    else:
                        ok_s = th.is_a(st, ts) or st == ts
                    if d in r.lhs.nodes and d not in r.retyped:
                        ok_d = th.is_a(dt, r.lhs.nodes[d].type)
                    else:
                        ok_d = th.is_a(dt, td) or dt == td
                else:
                    ok_s = th.is_a(st, r.lhs.nodes[s].type) if s in r.lhs.nodes else True
                    ok_d = th.is_a(dt, r.lhs.nodes[d].type) if d in r.lhs.nodes else True
                if ok_s and ok_d:
                    return True
        return False

    def _types_along(self, cur: State, prop: State, i: int) -> set[str]:
        """The types symbol ``i`` may have had on the way from ``cur`` to ``prop``: its
        type in each, and for a new one, the types a rule retypes into its final type
        (it may have been created as one of them and got its links then)."""
        out = {t for t in (cur.types.get(i), prop.types.get(i)) if t is not None}
        if i not in cur.types and i in prop.types:
            th, final = self.grammar.types, prop.types[i]
            for cr in self.rules:
                for n, t in cr.rule.retyped.items():
                    if t == final:
                        out.add(cr.rule.lhs.nodes[n].type)
                        out.update(x for x in th.names() if th.is_a(x, cr.rule.lhs.nodes[n].type))
        return out


_NO_SEQUENCE = "no sequence of rules produces the proposal"
EXTRA_SYMBOLS = 4   # temporary symbols the complete search may create and delete on the way


def _additions(start: State, prop: State, new_ids: list[int]) -> str:
    """The proposal's additions as a mission: new symbols (variables), retyped ones and
    the ends of new links (constants), new links."""
    new = set(new_ids)
    links = sorted(prop.links - start.links)
    ids = {i for i, t in prop.types.items() if start.types.get(i) != t} | {x for s, d, _ in links for x in (s, d)}
    if not ids:      # only deletions: any kept symbol makes a (trivially reached) mission
        ids = {next(i for i in prop.types if i not in new)} if len(prop.types) > len(new) else set()
    name = {i: (f"n{i}" if i in new else str(i)) for i in ids}
    nodes = " ".join(f"{name[i]}:{prop.types[i]}" for i in sorted(ids))
    edges = " ".join(f"{name[s]}->{name[d]}({l})" for s, d, l in links)
    return f"{{ {nodes} {edges} }}"


class _Exactly:
    """Is a state the proposal, up to the ids of the symbols created on the way?"""

    def __init__(self, prop: State, base: int):
        self.base = base
        self.prop = prop
        self.kept = {i: t for i, t in prop.types.items() if i < base}
        self.kept_links = frozenset(k for k in prop.links if k[0] < base and k[1] < base)
        self.graph = _created_part(prop.types, prop.links, base)
        # The planner's canonical key: equal keys are the same graph up to renaming.
        self.key = State(prop.types, prop.links, max(prop.types, default=0) + 1, base).key()
        self.shape = _shape(prop.types, prop.links, base)

    def __call__(self, st: State) -> bool:
        if len(st.types) != len(self.prop.types) or len(st.links) != len(self.prop.links):
            return False
        base = self.base
        if any(self.kept.get(i) != t for i, t in st.types.items() if i < base):
            return False
        if sum(1 for i in st.types if i < base) != len(self.kept):
            return False
        if frozenset(k for k in st.links if k[0] < base and k[1] < base) != self.kept_links:
            return False
        if st.key() == self.key:
            return True
        if _shape(st.types, st.links, base) != self.shape:   # VF2 only where no invariant tells them apart
            return False
        return bool(nx.is_isomorphic(_created_part(st.types, st.links, base), self.graph,
                                     node_match=lambda a, b: a["t"] == b["t"],
                                     edge_match=lambda a, b: a["l"] == b["l"]))


def _shape(types: dict[int, str], links: frozenset[LinkKey], base: int) -> Counter[tuple[object, ...]]:
    """An isomorphism invariant of the created part: each created symbol's type and
    the labels, directions and (kept) far ends of its links."""
    around: dict[int, list[tuple[str, int, int]]] = {i: [] for i in types if i >= base}
    for s, d, l in links:
        if s >= base:
            around[s].append((l, 1, d if d < base else -1))
        if d >= base:
            around[d].append((l, 0, s if s < base else -1))
    return Counter((types[i], tuple(sorted(ls))) for i, ls in around.items())


def _created_part(types: dict[int, str], links: frozenset[LinkKey], base: int) -> nx.DiGraph:
    """The created symbols with their links (an edge holds the set of its labels); a
    kept symbol they link to is a node labelled by its id, so isomorphism keeps it fixed."""
    g = nx.DiGraph()
    for i, t in types.items():
        if i >= base:
            g.add_node(i, t=t)
    labels: dict[tuple[int, int], set[str]] = {}
    for s, d, l in links:
        if s >= base or d >= base:
            for x in (s, d):
                if x < base:
                    g.add_node(x, t=f"#{x}")
            labels.setdefault((s, d), set()).add(l)
    for (s, d), ls in labels.items():
        g.add_edge(s, d, l=frozenset(ls))
    return g


def _difference(cur: State, prop: State) -> Difference:
    """What differs between two states: the symbols typed otherwise (or in one only), the links in one only."""
    return _retyped_ids(cur.types, prop.types), cur.links ^ prop.links


def _retyped_ids(a: dict[int, str], b: dict[int, str]) -> frozenset[int]:
    """The symbols typed otherwise in ``a`` and ``b``, or in one of them only: at C speed,
    without a tuple per symbol (a big model's types are compared on every proposal)."""
    ids = list(a)
    return frozenset(a.keys() ^ b.keys()).union(compress(ids, map(ne, a.values(), map(b.get, ids))))


def _difference_key(st: State, types: frozenset[int], links: frozenset[LinkKey]
                    ) -> tuple[frozenset[LinkKey], frozenset[tuple[int, str | None]]]:
    """A state's identity, as its difference (``types``, ``links``) to the proposal."""
    return links, frozenset((i, st.types.get(i)) for i in types)


def _id_choices(cr: CompiledRule, free_ids: list[int], prop: State,
                match: Binding) -> Iterator[dict[str, int] | None]:
    """Proposal ids for the symbols ``cr`` creates.  Any free id will do, whatever
    its proposed type (a later rule may retype the created symbol); in a direct
    explanation every link the rule creates is one the proposal has, so only ids
    with those links to the matched symbols and to each other are tried."""
    n = len(cr.created)
    if n == 0:
        yield None
        return
    if len(free_ids) < n:
        return
    names = [v for v, _ in cr.created]
    pl = prop.links
    links = cr.rule.links_created
    # Candidates per created node from its links to matched symbols.
    cands: dict[str, list[int]] = {}
    for v in names:
        ok = []
        for i in free_ids:
            for s, d, l in links:
                if s == v and d in match and (i, match[d], l) not in pl:
                    break
                if d == v and s in match and (match[s], i, l) not in pl:
                    break
            else:
                ok.append(i)
        if not ok:
            return
        cands[v] = ok
    among = [(s, d, l) for s, d, l in links if s in cands and d in cands]
    chosen: dict[str, int] = {}

    def rec(k: int) -> Iterator[dict[str, int]]:
        if k == n:
            yield dict(chosen)
            return
        v = names[k]
        for i in cands[v]:
            if i in chosen.values():
                continue
            chosen[v] = i
            if all((chosen[s], chosen[d], l) in pl for s, d, l in among if s in chosen and d in chosen):
                yield from rec(k + 1)
            del chosen[v]

    try:
        yield from rec(0)
    finally:
        # It refers to itself: a cycle, else freed only by the garbage collector, with all it holds.
        rec = None  # type: ignore[assignment]


def _moves_toward(prop: State, cr: CompiledRule, b: Binding, added: frozenset[LinkKey],
                  removed: frozenset[LinkKey]) -> bool:
    """Every change is one the proposal has, and none is undone later."""
    pt = prop.types
    for i in (b[v] for v, _ in cr.created):
        if i not in pt:
            return False
    for i in (b[v] for v in cr.rule.deleted):
        if i in pt:
            return False
    for v, t in cr.retyped:
        if pt.get(b[v]) != t:
            return False
    pl = prop.links
    for k in added:
        if k not in pl:
            return False
    return all(k not in pl for k in removed)


def _describe(cur: State, prop: State) -> str:
    parts = []
    for i, t in sorted(prop.types.items()):
        if i not in cur.types:
            parts.append(f"+symbol {i}:{t}")
        elif cur.types[i] != t:
            parts.append(f"symbol {i}: {cur.types[i]}->{t}")
    parts += [f"-symbol {i}:{t}" for i, t in sorted(cur.types.items()) if i not in prop.types]
    parts += [f"+link {s}->{d}({l})" for s, d, l in sorted(prop.links - cur.links)]
    parts += [f"-link {s}->{d}({l})" for s, d, l in sorted(cur.links - prop.links)]
    return ", ".join(parts[:12]) + (f", ... ({len(parts) - 12} more)" if len(parts) > 12 else "")


def verify(grammar: Grammar, current: WorldModel, proposed: WorldModel, time_limit: float | None = 1.0) -> VerifyResult:
    return Verifier(grammar).verify(current, proposed, time_limit)
