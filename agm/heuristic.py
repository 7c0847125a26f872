"""Relaxed-reachability heuristics over an abstraction of states.

Abstraction: every symbol becomes an abstract node labelled by its type,
except the mission's constants, which keep their identity (``#7``).  Facts
are "node N has a symbol of type T" and "a link N1 -label-> N2 exists".
Rules are grounded over abstract nodes (lifted, by joins over the facts
reachable from the start, so only useful groundings exist), with deletions and
negated links ignored: reaching the mission's facts in this relaxation costs
no more than in reality, so ``hmax`` (and LM-cut) is admissible (used by the
optimal search) and ``hadd`` and FF informative (FF, the cost of hadd's relaxed
plan, is used by the fast one).  Retyping a
non-constant symbol moves its links from one type node to another, which is
modelled by conditional actions.  Built once per (grammar, mission, start)
(``RelaxedHeuristic.cached`` reuses it across plans); per state only a small
Dijkstra runs, for the one value the search needs, cached by the abstract
state, whose facts are derived from the parent's when the search gives it.
The planner keeps every symbol of the start state distinct (``distinct=
"auto"``) while that relaxed task stays small: a finer abstraction, still a
relaxation, far more informative on e.g. logistics.
"""

from __future__ import annotations

import copy
import heapq
import itertools
import math
import time
import weakref
from collections import defaultdict
from collections.abc import Callable, Collection
from math import inf
from typing import TYPE_CHECKING, Literal

from . import counting, mutex
from . import formula as F
from .counting import InstanceCounts, link_kind
from .grammar import ComboRule, Grammar, Mission, Pattern, PatternLink, Rule
from .lmcut import Action, adders_of, lmcut
from .model import LinkKey
from .state import ORIGIN_DEPTH, Origin, State

if TYPE_CHECKING:
    from .rewrite import CompiledRule, Fingerprint, Move

# A node's grounding: (abstract label, type).
Ground = tuple[str, str]
# A rule's grounding, as ``_ground_rule`` keys it: (rule, sorted (node, grounding)).
GroundingKey = tuple[str, tuple[tuple[str, Ground], ...]]
# Facts of the relaxed task: ("T", label, type), ("L", label, link label, label),
# ("N", #a, link label, #b): that link between two constants is absent, ("C", ...)
# instance counts (counting.py), the
# goal, a marker that a grounding retyped a type-labelled node, and one that
# a grounding with conditional effects was applied.
TypeFact = tuple[Literal["T"], str, str]
LinkFact = tuple[Literal["L"], str, str, str]
AbsentFact = tuple[Literal["N"], str, str, str]
CountFact = tuple[Literal["C"], str, str, int]  # counting.py: >= n symbols of a label (of a type)
Fact = (TypeFact | LinkFact | AbsentFact | CountFact | tuple[Literal["GOAL"]] | tuple[Literal["PART"], int]
        | tuple[Literal["RETYPED"], GroundingKey] | tuple[Literal["APPLIED"], GroundingKey])
# An effect's conditional adds: (the facts its ``when`` needs, the facts it adds then).
CondAdds = list[tuple[tuple[Fact, ...], set[Fact]]]
# ``_seen_actions``: rule groundings and ("transfer", marker, fact, derived fact).
SeenKey = GroundingKey | tuple[str, Fact, Fact, Fact]
# A node in grounding order: (node, (bound node, label, node is dst) it is reached
# through or None, the types it may have, the links to test once it is bound).
_Step = tuple[str, tuple[str, str, bool] | None, Collection[str], list[tuple[str, str, str]]]
MissionKey = tuple[tuple[tuple[str, str], ...], tuple[tuple[str, str, str, bool], ...]]
# RelaxedHeuristic.cached: (id(grammar), its fingerprint, mission, initial types,
# initial links, active_only, distinct, hierarchical).
BuildKey = tuple[int, "Fingerprint", MissionKey, frozenset[tuple[int, str]], frozenset[LinkKey], bool, str, bool]
_NONE: dict[int, Origin] = {}


_BUILT: dict[BuildKey, tuple[weakref.ref[Grammar], RelaxedHeuristic]] = {}  # see RelaxedHeuristic.cached
RECENT_COUNTS = 2048  # abstract counts kept for recently generated states (a bounded cache)
ORIGIN_LIMIT = 5000  # "auto": largest relaxed task with origin labels before falling back to types
FINE_LIMIT = 400  # "auto" keeps every symbol distinct while the relaxed task has at most this many actions
# ... and while grounding it takes at most this many partial bindings: a tier that
# is abandoned should cost little (a fraction of a second), and one that needs
# more work than this also costs more per evaluation than it saves.
FINE_WORK: int | None = 20_000
ORIGIN_WORK: int | None = None


class _TooBig(Exception):
    pass


class BuildTimeout(Exception):
    """The relaxed task was not built before the deadline given."""


JOINT_GOALS = 256  # a mission's groundings enumerated whole up to this many, else part by part
WHEN_BINDINGS = 4096  # a `when` is one relaxed action per binding of its terms up to this many, else unconditional


# The LHS nodes a rule's edits touch, those it retypes, and the links between LHS
# nodes it deletes or creates (RelaxedHeuristic._signature).
_SignatureSpec = tuple[list[str], set[str], list[tuple[str, str, str]]]


def _with_delta(counts: dict[int, int], delta: dict[int, int]) -> dict[int, int]:
    out = dict(counts)
    for f, d in delta.items():
        k = out.get(f, 0) + d
        if k > 0:
            out[f] = k
        else:
            out.pop(f, None)
    return out


def _signature_spec(cr: CompiledRule) -> _SignatureSpec | None:
    """``_SignatureSpec`` of a rule; None for a rule with an effect or a deletion
    (its change needs more than that)."""
    if cr.effect is not None or cr.deleted:
        return None
    lhs = cr.rule.lhs.nodes
    edits = [*cr.links_deleted, *cr.links_created]
    nodes = sorted({n for s, d, _ in edits for n in (s, d) if n in lhs} | {n for n, _ in cr.retyped})
    return nodes, {n for n, _ in cr.retyped}, [k for k in edits if k[0] in lhs and k[1] in lhs]


def _components(p: Pattern, constants: set[str]) -> list[Pattern]:
    """``p`` split where only constants join it: one pattern per group of linked
    variables (with the constants they link to), and one of the constants alone."""
    group = {n: n for n in p.nodes if n not in constants}

    def find(n: str) -> str:
        while group[n] != n:
            group[n] = group[group[n]]
            n = group[n]
        return n
    for l in p.links:
        if l.src in group and l.dst in group:
            group[find(l.src)] = find(l.dst)
    roots: dict[str, list[str]] = defaultdict(list)
    for n in group:
        roots[find(n)].append(n)
    if len(roots) <= 1:
        return [p]
    parts = []
    for members in roots.values():
        ms = set(members)
        links = [l for l in p.links if l.src in ms or l.dst in ms]
        nodes = ms | {x for l in links for x in (l.src, l.dst)}
        parts.append(Pattern({n: p.nodes[n] for n in p.nodes if n in nodes}, links))
    rest = [l for l in p.links if l.src in constants and l.dst in constants]
    parts.append(Pattern({n: p.nodes[n] for n in p.nodes if n in constants}, rest))
    return parts


def _context(sigma: dict[str, Ground], nodes: tuple[str, ...], nest: bool) -> str:
    """The context part of a created symbol's label, nested as ``rewrite`` nests
    origins (ORIGIN_DEPTH origins at most, the largest dropped first), or with
    the constants only."""
    ctx = [lb if lb[0] == "#" or (nest and lb[0] == "@") else "" for lb in (sigma[u][0] for u in nodes)]
    while 1 + sum(lb.count("@") for lb in ctx) > ORIGIN_DEPTH:
        i = max((i for i, lb in enumerate(ctx) if lb.startswith("@")), key=lambda i: ctx[i].count("@"))
        ctx[i] = ""
    return ",".join(ctx)


def _mission_key(mission: Mission) -> MissionKey:
    p = mission.pattern
    return (tuple((n, node.type) for n, node in p.nodes.items()),
            tuple((l.src, l.dst, l.label, l.negated) for l in p.links))


class RelaxedHeuristic:
    @classmethod
    def cached(cls, grammar: Grammar, mission: Mission, initial: State, active_only: bool = True,
               distinct: str = "constants", hierarchical: bool = True) -> RelaxedHeuristic:
        """A heuristic equal to ``RelaxedHeuristic(grammar, mission, initial,
        active_only, distinct)``, reusing the relaxed task built for an earlier
        call on the same grammar (unchanged), mission and initial structure.
        The returned object is private to the caller (its per-search state is
        its own); the relaxed task and the cache of values are shared."""
        from .rewrite import grammar_fingerprint
        key: BuildKey = (id(grammar), grammar_fingerprint(grammar), _mission_key(mission),
                         frozenset(initial.types.items()), initial.links, active_only, distinct, hierarchical)
        hit = _BUILT.get(key)
        proto: RelaxedHeuristic
        if hit is not None and hit[0]() is grammar:
            proto = hit[1]
        else:
            proto = cls(grammar, mission, initial, active_only, distinct, hierarchical)
            try:
                ref = weakref.ref(grammar)
            except TypeError:
                return proto
            if len(_BUILT) > 64:
                _BUILT.clear()
            _BUILT[key] = (ref, proto)
        h = copy.copy(proto)
        h._pc_state, h._pc, h._recent = None, {}, {}
        return h

    def __init__(self, grammar: Grammar, mission: Mission, initial: State, active_only: bool = True,
                 distinct: str = "constants", hierarchical: bool = True, deadline: float | None = None):
        """``deadline`` (a ``time.perf_counter()`` value): past it the build raises
        ``BuildTimeout``, so that a caller's time limit holds while it builds.
        ``distinct``: which symbols keep their identity in the abstraction:
        ``"constants"`` (the mission's), ``"all"`` (every symbol of
        ``initial``; created ones are still abstracted by type), or ``"auto"``
        ("all" while the relaxed task stays small, FINE_LIMIT actions, else
        "constants").  Every choice is a relaxation: hmax stays admissible."""
        self.hierarchical = hierarchical  # False: leave hierarchical rules out of the relaxation
        self._deadline = deadline
        if distinct == "auto":
            # Finest abstraction first; coarser ones when the relaxed task grows too big.
            # Nested origins ("the mug on the table of room 3") multiply labels: where the
            # finest task is too big, flat ones ("a mug on a table found from room 3"),
            # then types.
            mission_consts = self._mission_consts(mission, initial)
            for consts, nest, limit, work in ((set(initial.types), True, FINE_LIMIT, FINE_WORK),
                                              (mission_consts, False, ORIGIN_LIMIT, ORIGIN_WORK)):
                try:
                    self._build(grammar, mission, initial, active_only, consts, limit, True, nest, work)
                    self._work_left: int | None = None  # (groundings asked for later are not bounded)
                    return
                except _TooBig:
                    pass
            distinct = "constants"
        consts = set(initial.types) if distinct == "all" else self._mission_consts(mission, initial)
        self._build(grammar, mission, initial, active_only, consts, None, origins=distinct != "constants")

    @staticmethod
    def _mission_consts(mission: Mission, initial: State) -> set[int]:
        return {int(c) for c in mission.constants.values()} & set(initial.types)

    def _build(self, grammar: Grammar, mission: Mission, initial: State, active_only: bool, consts: set[int],
               limit: int | None, origins: bool = True, nest: bool = True, work: int | None = None) -> None:
        self.grammar = grammar
        self.origins = origins  # label created symbols by origin (else by type)
        self.nest = nest        # ... by nested origins (else by the constants they were linked to only)
        self._limit = limit
        self._work_left = work  # partial groundings this build may still try (None: no bound)
        self.th = grammar.types
        self.consts = consts
        self.fact_id: dict[Fact, int] = {}
        self.actions: list[Action] = []
        self._seen_actions: set[SeenKey] = set()
        # Absent links between constants are facts too (as negative preconditions are
        # in SAS+): once "robot -walls-> #3" holds and nothing deletes it, a rule
        # needing it absent is dead.  Labels an effect may delete are left out.
        self._effect_deleted = {a.label for r in grammar.rules.values() if isinstance(r, Rule) and r.effect
                                for a, positive, _ in F.effect_literals(r.effect) if not positive}
        self._const_deleters: list[tuple[int, str]] = []  # (action, constant label it deletes)
        self.grounding_of: dict[int, GroundingKey] = {}  # action index -> the rule grounding it is
        self.created_by: dict[int, list[tuple[str, str]]] = {}  # action -> (label, type) it creates
        self._retyped_by: dict[int, list[tuple[str, str, str]]] = {}  # action -> (label, old, new type)
        self._linked_by: dict[int, list[tuple[str, str]]] = {}  # counting.py's link chains
        self._retype_links: dict[int, dict[str, set[str]]] = {}
        self.counts_wanted = origins and counting.applies(grammar)
        self._deleted_labels = {lb for r in grammar.rules.values() if isinstance(r, Rule)
                                for _, _, lb in r.links_deleted}
        # Each rule once, at the least cost it is applied for (a rule's groundings
        # are relaxed actions once each: a dearer copy must not hide a cheaper one).
        cheapest: dict[str, tuple[Rule, float]] = {}
        for r in grammar.rules.values():
            if (active_only and not r.active) or (r.hierarchical and not self.hierarchical):
                continue
            uses: list[tuple[Rule, float]]
            if isinstance(r, ComboRule):
                # A combo's parts are applied together for the combo's cost: a share of it
                # each, so that the parts of one application cost what it does (admissible:
                # a plan's relaxation costs no more than the plan).
                share = r.plan_cost / len(r.parts)
                uses = [(part, share) for p in r.parts
                        if isinstance(part := grammar.rules[p.rule], Rule)]  # (check_grammar: no nested combos)
            else:
                uses = [(r, r.plan_cost)]
            for rule, c in uses:
                if rule.name not in cheapest or c < cheapest[rule.name][1]:
                    cheapest[rule.name] = (rule, c)
        rules = list(cheapest.values())
        # Reachable facts, with join indexes, grown to a fixpoint.
        self.reach: set[Fact] = set()
        self.t_by_label: dict[str, set[str]] = defaultdict(set)
        self.labels_by_type: dict[str, set[str]] = defaultdict(set)
        self._link_labels: set[str] = set()  # the labels of reached links
        self.out: dict[tuple[str, str], set[str]] = defaultdict(set)
        self.inc: dict[tuple[str, str], set[str]] = defaultdict(set)
        self._reached_kinds: set[tuple[str, str]] = set()  # ("T", type) / ("L", label) of facts reached lately
        self._step_cache: dict[tuple[int, frozenset[str]], tuple[Pattern, list[_Step]]] = {}
        self._add_reach_all(self.abstract_facts(initial))
        self._check_deadline()
        retypes: list[tuple[Fact, str, str]] = []
        # Semi-naive: after the first round, a rule is grounded again only if a fact
        # its left-hand side could use (a type of one of its nodes, a label of one of
        # its links) was reached in the round before; a rule with an effect always
        # (its quantifiers range over every reached symbol).
        # A rule is not grounded (in any round) while a node of its left-hand side has no
        # reached symbol of its types, or a link of it no reached link of its label.
        needs = {r.name: ([self.th.descendants(node.type) for node in r.lhs.nodes.values()],
                          {l.label for l in r.lhs.positive}) for r, _ in rules}
        reads: dict[str, set[tuple[str, str]] | None] = {r.name: None if r.effect is not None else
                {("T", t) for ts in needs[r.name][0] for t in ts} | {("L", lb) for lb in needs[r.name][1]}
                for r, _ in rules}
        lbt, link_labels = self.labels_by_type, self._link_labels
        fresh: set[tuple[str, str]] | None = None     # None: the first round, every rule
        changed = True
        while changed:
            n_before = len(self.reach)
            self._reached_kinds = set()
            for r, cost in rules:
                self._check_deadline()
                need = reads[r.name]
                if fresh is not None and need is not None and need.isdisjoint(fresh):
                    continue
                node_types, labels = needs[r.name]
                if not labels <= link_labels or not all(any(t in lbt for t in ts) for ts in node_types):
                    continue
                self._ground_rule(r, cost, retypes)
                if limit is not None and len(self.actions) > limit:
                    raise _TooBig
            self._retype_transfers(retypes)
            fresh = self._reached_kinds
            changed = len(self.reach) != n_before
        self.goal = self.intern(("GOAL",))
        goal_actions = self._goal_actions(mission.pattern, {n: (f"#{c}") for n, c in mission.constants.items()})
        self.counts = (InstanceCounts(self, goal_actions, self.created_by, self._retyped_by, self._linked_by,
                                      self._retype_links) if self.counts_wanted else None)
        if limit is not None and len(self.actions) > limit:
            raise _TooBig
        for ai, lb in self._const_deleters:  # a deleted constant's links go with it
            self.actions[ai][1].extend(i for f, i in self.fact_id.items()
                                       if f[0] == "N" and lb in (f[1], f[3]) and i not in self.actions[ai][1])
        dead: set[int] = set()
        if counting.applies(grammar) and not initial.origin:  # (count facts of a start are not derived here)
            start = {self.fact_id[f] for f in self.abstract_facts(initial) if f in self.fact_id}
            start |= {i for f, i in self.fact_id.items()
                      if f[0] == "N" and (int(f[1][1:]), int(f[3][1:]), f[2]) not in initial.links}
            dead = mutex.dead_actions(self, start)
        self._index(dead)
        self.n_facts = len(self.fact_id)
        self._cmax: dict[frozenset[int], float] = {}
        self._cadd: dict[frozenset[int], float] = {}
        self._clm: dict[frozenset[int], float] = {}
        self._cff: dict[frozenset[int], float] = {}
        self._adders: list[list[int]] | None = None
        self._olabels: dict[Origin, str] = {}
        # counts of recently made states and moves (a move's as its parent's and a delta)
        self._recent: dict[int, tuple[State | Move, dict[int, int] | tuple[dict[int, int], dict[int, int]]]] = {}
        self._probe: list[str] | None = None  # labels whose links move_facts follows
        self._deltas: dict[tuple[str, tuple[object, ...], tuple[bool, ...]], dict[int, int]] = {}  # by _signature
        self._pf: frozenset[int] = frozenset()  # the facts of _pc_state
        self._sig_spec: dict[str, _SignatureSpec | None] = {}
        self._pc_state: State | None = None  # the state whose abstract counts are in _pc
        self._pc: dict[int, int] = {}

    # -- facts ----------------------------------------------------------------
    def label(self, sid: int, typ: str, state: State | None = None) -> str:
        """A constant is itself (``#7``); a symbol created during search is
        labelled by where it came from (``@rule.node[#2]``: the rule, its node,
        and the constants it was linked to), so that "a table in room 3" and
        "a table in room 2" stay apart; any other symbol is its type."""
        if sid in self.consts:
            return f"#{sid}"
        if state is not None and self.origins:
            o = state.origin.get(sid)
            if o is not None:
                return self.origin_label(o)
        return typ

    def origin_label(self, o: Origin) -> str:
        lb = self._olabels.get(o)
        if lb is None:
            consts = self.consts
            nest = self.nest
            ctx = ",".join((self.origin_label(c) if nest else "") if isinstance(c, tuple)
                           else (f"#{c}" if c in consts else "") for c in o[2])
            lb = self._olabels[o] = f"@{o[0]}.{o[1]}[{ctx}]"
        return lb

    def _labels(self, state: State) -> dict[int, str]:
        consts, origin = self.consts, (state.origin if self.origins else _NONE)
        if not consts and not origin:
            return state.types
        ol = self.origin_label
        return {i: (f"#{i}" if i in consts else (ol(origin[i]) if i in origin else t))
                for i, t in state.types.items()}

    def abstract_facts(self, state: State) -> set[Fact]:
        types = state.types
        lab = self._labels(state)
        out: set[Fact] = {("T", lab[i], t) for i, t in types.items()}
        out |= {("L", lab[s], l, lab[d]) for s, d, l in state.links}
        return out

    def intern(self, f: Fact) -> int:
        i = self.fact_id.get(f)
        if i is None:
            i = self.fact_id[f] = len(self.fact_id)
        return i

    def _check_deadline(self) -> None:
        if self._deadline is not None and time.perf_counter() > self._deadline:
            raise BuildTimeout("the time limit was reached building the heuristic")

    def _add_reach_all(self, facts: set[Fact]) -> None:
        """``_add_reach`` for many facts at once (a big world's start: one pass per index)."""
        facts = facts - self.reach
        self.reach |= facts
        t_by_label, labels_by_type, out, inc = self.t_by_label, self.labels_by_type, self.out, self.inc
        types: set[str] = set()
        labels: set[str] = set()
        for f in facts:
            if f[0] == "T":
                t_by_label[f[1]].add(f[2])
                labels_by_type[f[2]].add(f[1])
                types.add(f[2])
            elif f[0] == "L":
                out[(f[1], f[2])].add(f[3])
                inc[(f[3], f[2])].add(f[1])
                labels.add(f[2])
        self._link_labels |= labels
        self._reached_kinds |= {("T", t) for t in types} | {("L", lb) for lb in labels}

    def _add_reach(self, f: Fact) -> None:
        if f in self.reach:
            return
        self.reach.add(f)  # (ids only for the facts actions use: a big world's are many)
        if f[0] == "T":
            self.t_by_label[f[1]].add(f[2])
            self.labels_by_type[f[2]].add(f[1])
            self._reached_kinds.add(("T", f[2]))
        elif f[0] == "L":
            self.out[(f[1], f[2])].add(f[3])
            self.inc[(f[3], f[2])].add(f[1])
            self._link_labels.add(f[2])
            self._reached_kinds.add(("L", f[2]))

    # -- lifted grounding -------------------------------------------------
    def _steps(self, p: Pattern, fixed: set[str]) -> list[_Step]:
        """``_make_order``'s nodes with, per node, the types it may have and the links to test
        once it is bound (to nodes bound before it): what a grounding needs of the pattern."""
        key = (id(p), frozenset(fixed))
        hit = self._step_cache.get(key)
        if hit is not None and hit[0] is p:      # (held with the pattern: an id is not reused while cached)
            return hit[1]
        positive = p.positive
        placed: set[str] = set()
        steps: list[_Step] = []
        for n, via in self._make_order(p, fixed):
            placed.add(n)
            steps.append((n, via, self.th.descendants(p.nodes[n].type),
                          [(l.src, l.label, l.dst) for l in positive
                           if n in (l.src, l.dst) and l.src in placed and l.dst in placed]))
        self._step_cache[key] = (p, steps)
        return steps

    @staticmethod
    def _make_order(p: Pattern, fixed: set[str]) -> list[tuple[str, tuple[str, str, bool] | None]]:
        adj: defaultdict[str, list[PatternLink]] = defaultdict(list)
        for l in p.positive:
            adj[l.src].append(l)
            adj[l.dst].append(l)
        order: list[tuple[str, tuple[str, str, bool] | None]] = []
        placed: set[str] = set()
        remaining = list(p.nodes)
        while remaining:
            linked = [n for n in remaining if any((l.src in placed) or (l.dst in placed) for l in adj[n])]
            pool = [n for n in remaining if n in fixed] or linked or remaining
            n = pool[0]
            via: tuple[str, str, bool] | None = None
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

    def _groundings(self, p: Pattern, fixed: dict[str, str] | None = None) -> list[dict[str, Ground]]:
        """Assignments node -> (label, type) whose facts are all reachable."""
        fixed = fixed or {}
        reach = self.reach
        # Per position of the order: the node, how its candidates are found, the
        # types it may have, and the links to test once it is bound (those to
        # nodes bound before it).  The indexes do not change during one call.
        steps: list[tuple[str, tuple[str, str, bool] | None, Collection[str], Collection[str],
                          list[tuple[str, str, str]]]] = []
        lbt = self.labels_by_type
        for n, via, allowed, checks in self._steps(p, set(fixed)):
            pool: Collection[str] = ()
            if n in fixed:
                pool = (fixed[n],)
            elif via is None:
                pool = {lb for t in allowed for lb in lbt.get(t, ())}
            steps.append((n, via, allowed, pool, checks))
        out: list[dict[str, Ground]] = []
        sigma: dict[str, Ground] = {}
        taken: set[str] = set()  # constants bound so far: a constant is one symbol (injective)

        t_by_label, out_idx, inc_idx = self.t_by_label, self.out, self.inc
        last, limit, check = len(steps), self._limit, self._check_deadline
        # Partial groundings tried (past the build's bound, ``_TooBig``): counted here, the
        # bound's account settled once at the end.
        work = self._work_left
        calls = [0]

        def rec(i: int) -> None:
            n_calls = calls[0] = calls[0] + 1
            if not n_calls & 255:
                check()
            if work is not None and n_calls > work:
                raise _TooBig
            if i == last:
                out.append(dict(sigma))
                if limit is not None and len(out) > limit:
                    raise _TooBig
                return
            n, via, allowed, labels, checks = steps[i]
            if via is not None and n not in fixed:
                other, label, n_is_dst = via
                ol = sigma[other][0]
                labels = out_idx.get((ol, label), ()) if n_is_dst else inc_idx.get((ol, label), ())
            for lb in labels:
                const = lb[0] == "#"
                if const and lb in taken:
                    continue
                types = t_by_label.get(lb)
                if not types:
                    continue
                # The links to test read labels only: once per label, not per type.
                ok = True
                for a, lab, b in checks:
                    if ("L", lb if a == n else sigma[a][0], lab, lb if b == n else sigma[b][0]) not in reach:
                        ok = False
                        break
                if not ok:
                    continue
                if const:
                    taken.add(lb)
                for t in types:
                    if t in allowed:
                        sigma[n] = (lb, t)
                        rec(i + 1)
                        del sigma[n]
                if const:
                    taken.discard(lb)

        try:
            rec(0)
        finally:
            if work is not None:
                self._work_left = work - calls[0]
            # It refers to itself: a cycle, else freed only by the garbage collector, with all it holds.
            rec = None  # type: ignore[assignment]
        return out

    def _goal_actions(self, p: Pattern, fixed: dict[str, str]) -> list[tuple[int, dict[str, Ground]]]:
        """The mission's relaxed actions, as (index, grounding): one per grounding of
        the whole pattern, or, where its independent parts (variables linked only
        through constants) have more than JOINT_GOALS groundings together, one per
        grounding of each part, the goal needing every part.  The grounding of the
        second kind holds the variables every grounding maps alike (for counting)."""
        parts = _components(p, set(fixed))
        per = [self._groundings(part, fixed) for part in parts]
        out: list[tuple[int, dict[str, Ground]]] = []
        if math.prod(len(g) for g in per) <= JOINT_GOALS:
            for combo in itertools.product(*per):
                sigma = {k: v for g in combo for k, v in g.items()}
                out.append((len(self.actions), sigma))
                self.actions.append((self._pattern_facts(p, sigma), [self.goal], 0.0))
            return out
        done = []
        forced: dict[str, Ground] = {}
        for k, (part, gs) in enumerate(zip(parts, per)):
            f = self.intern(("PART", k))
            done.append(f)
            for sigma in gs:
                self.actions.append((self._pattern_facts(part, sigma), [f], 0.0))
            for v in part.nodes:
                if v not in fixed and gs and all(g[v] == gs[0][v] for g in gs):
                    forced[v] = gs[0][v]
        out.append((len(self.actions), forced))
        self.actions.append((sorted(done), [self.goal], 0.0))
        return out

    def _pattern_facts(self, p: Pattern, sigma: dict[str, Ground]) -> list[int]:
        pre = {self.intern(("T", sigma[n][0], sigma[n][1])) for n in p.nodes}
        pre |= {self.intern(("L", sigma[l.src][0], l.label, sigma[l.dst][0])) for l in p.positive}
        for l in p.links:
            if l.negated and (f := self._absent(sigma[l.src][0], l.label, sigma[l.dst][0])) is not None:
                pre.add(self.intern(f))
        return sorted(pre)

    def _absent(self, a: str, label: str, b: str) -> AbsentFact | None:
        """The fact "no link a -label-> b", where both are constants and no effect deletes ``label``."""
        if a[0] == "#" and b[0] == "#" and label not in self._effect_deleted:
            return ("N", a, label, b)
        return None

    def _ground_rule(self, r: Rule, cost: float, retypes: list[tuple[Fact, str, str]]) -> None:
        for sigma in self._groundings(r.lhs):
            key: GroundingKey = (r.name, tuple(sorted(sigma.items())))
            if key in self._seen_actions:
                continue
            self._seen_actions.add(key)
            pre = self._pattern_facts(r.lhs, sigma)
            tau: dict[str, Ground] = {}
            # Retyping a non-constant symbol moves its links to another type
            # node: zero-cost transfer actions enabled by this marker fact, so
            # that one retype pays once however many links move (additive
            # heuristics such as LM-cut stay admissible).
            marker: Fact = ("RETYPED", key)
            moves: list[tuple[str, str]] = []
            for n, node in r.rhs.nodes.items():
                if n not in sigma:                                       # created
                    if self.origins:
                        tau[n] = (f"@{r.name}.{n}[{_context(sigma, r.creation_context[n], self.nest)}]",
                                  node.type)
                    else:
                        tau[n] = (node.type, node.type)
                elif n in r.retyped:
                    lb = sigma[n][0]
                    keeps = lb[0] in "#@"  # identity labels survive retyping
                    tau[n] = (lb if keeps else node.type, node.type)
                    if not keeps:
                        moves.append((sigma[n][1], node.type))
                else:
                    tau[n] = sigma[n]
            adds: set[Fact] = {("T", lb, t) for lb, t in tau.values()}
            if r.effect is not None:
                adds |= self._effect_retypes(r.effect, tau, moves)
            if moves:
                adds.add(marker)
                retypes += [(marker, old, new) for old, new in moves]
            rhs_links = dict.fromkeys([l.key for l in r.rhs.positive] + r.links_created)
            adds |= {("L", tau[s][0], lb, tau[d][0]) for s, d, lb in rhs_links}
            before = {**tau, **sigma}
            for s, d, lb in r.links_deleted:
                if (gone := self._absent(before[s][0], lb, before[d][0])) is not None:
                    adds.add(gone)
            self._const_deleters += [(len(self.actions), sigma[n][0]) for n in r.deleted if sigma[n][0][0] == "#"]
            cond_adds: CondAdds = []
            if r.effect is not None:
                plain, cond_adds = self._effect_adds(r.effect, tau)
                adds |= plain
            applied: Fact = ("APPLIED", key)
            if cond_adds:
                adds.add(applied)
            for f in adds:
                self._add_reach(f)
            for _, fs in cond_adds:
                for f in fs:
                    self._add_reach(f)
            ai = len(self.actions)
            self.grounding_of[ai] = key
            self.created_by[ai] = [tau[n] for n in r.created]
            self._retyped_by[ai] = [(sigma[n][0], sigma[n][1], t) for n, t in r.retyped.items()
                                    if sigma[n][0][0] == "@"]
            if self.counts_wanted:
                self._note_links(ai, r, sigma, tau)
            held = set(pre)  # what the rule needs it does not add: no-op adds would make it look relevant
            self.actions.append((pre, sorted({i for i in map(self.intern, adds) if i not in held}), cost))
            # A ``when`` fires once the grounding was applied and its condition
            # holds (in either order: relaxed, so never more than the real cost).
            # Free, so that one application is paid once however many fire.
            for need, fs in cond_adds:
                self.actions.append((sorted({self.intern(applied), *map(self.intern, need)}),
                                     sorted(map(self.intern, fs)), 0.0))
            if self._limit is not None and len(self.actions) > self._limit:
                raise _TooBig

    def _note_links(self, ai: int, r: Rule, sigma: dict[str, Ground], tau: dict[str, Ground]) -> None:
        """For counting.py: the links between a constant and an identity-labelled
        symbol that action ``ai`` adds, and those its retyped symbols need (of
        labels no rule deletes)."""
        made = []
        for s, d, lb in r.links_created:
            a, b = tau[s][0], tau[d][0]
            if a[0] == "#" and b[0] == "@":
                made.append((b, link_kind(a, lb, True)))
            elif a[0] == "@" and b[0] == "#":
                made.append((a, link_kind(b, lb, False)))
        self._linked_by[ai] = made
        needed: dict[str, set[str]] = {}
        for n in r.retyped:
            x = sigma[n][0]
            if x[0] != "@":
                continue
            needed[x] = {link_kind(sigma[l.src][0], l.label, True) if l.dst == n
                         else link_kind(sigma[l.dst][0], l.label, False)
                         for l in r.lhs.positive if l.label not in self._deleted_labels
                         and ((l.dst == n and sigma[l.src][0][0] == "#") or (l.src == n and sigma[l.dst][0][0] == "#"))}
        self._retype_links[ai] = needed

    def _quantified_labels(self, qtype: str, tau: dict[str, Ground]) -> set[Ground]:
        """(label, type) of every symbol an effect's ``forall x:qtype`` may
        bind: symbols of the world and those this rule creates or retypes."""
        out = {(lb, d) for d in self.th.descendants(qtype) for lb in self.labels_by_type.get(d, ())}
        out |= {(d, d) for d in self.th.descendants(qtype)}
        out |= {(lb, t) for lb, t in tau.values() if self.th.is_a(t, qtype)}
        return out

    def _effect_adds(self, effect: F.Formula, tau: dict[str, Ground]) -> tuple[set[Fact], CondAdds]:
        """Link facts the rule's ``effect`` may add (relaxed: every symbol a term
        may bind): those added whatever the state holds, and, for each binding
        of a ``when``'s terms, the facts its condition needs and those it adds."""
        qtypes = F.quantified_types(effect)
        every = {lb for lbs in self.labels_by_type.values() for lb in lbs} | {lb for lb, _ in tau.values()}

        def labels(t: str) -> set[str]:
            if t in tau:
                return {tau[t][0]}
            if t in qtypes:
                return {lb for lb, _ in self._quantified_labels(qtypes[t], tau)}
            return every

        out: set[Fact] = set()
        when: dict[tuple[Fact, ...], set[Fact]] = defaultdict(set)
        for atom, positive, conds in F.effect_literals(effect):
            if not positive:
                continue
            # A condition on a term that is neither a rule variable nor quantified
            # (a symbol id) is dropped: its label depends on the abstraction.
            need = [c for c in conds if all(t in tau or t in qtypes for t in (c.src, c.dst))]
            terms = sorted({t for a in (atom, *need) for t in (a.src, a.dst)})
            choices = [sorted(labels(t)) for t in terms]
            if not need or math.prod(map(len, choices)) > WHEN_BINDINGS:
                out |= {("L", a, atom.label, b) for a in labels(atom.src) for b in labels(atom.dst)}
                continue
            for combo in itertools.product(*choices):
                b = dict(zip(terms, combo))
                when[tuple(sorted({("L", b[c.src], c.label, b[c.dst]) for c in need}))].add(
                    ("L", b[atom.src], atom.label, b[atom.dst]))
        return out, list(when.items())

    def _effect_retypes(self, effect: F.Formula, tau: dict[str, Ground], moves: list[tuple[str, str]]) -> set[Fact]:
        """Type facts an effect's ``(retype x T)`` may add (relaxed: every
        symbol ``x`` may bind); a type-labelled symbol's links move along."""
        qtypes = F.quantified_types(effect)
        out: set[Fact] = set()
        for rt in F.retypes(effect):
            if rt.var in tau:
                cands = {tau[rt.var]}
            elif rt.var in qtypes:
                cands = self._quantified_labels(qtypes[rt.var], tau)
            else:
                continue
            for lb, old in cands:
                if lb[0] in "#@":
                    out.add(("T", lb, rt.type))
                else:
                    out.add(("T", rt.type, rt.type))
                    moves.append((old, rt.type))
        return out

    def _retype_transfers(self, retypes: list[tuple[Fact, str, str]]) -> None:
        """A retyped (non-constant) symbol keeps its links: from each reachable
        link fact on the old type node, derive the same link on the new one."""
        for marker, old, new in retypes:
            m = self.intern(marker)
            for f in [f for f in self.reach if f[0] == "L" and old in (f[1], f[3])]:
                both: tuple[LinkFact | None, LinkFact | None] = (("L", new, f[2], f[3]) if f[1] == old else None,
                                                                  ("L", f[1], f[2], new) if f[3] == old else None)
                for derived in both:
                    if derived is None:
                        continue
                    key = ("transfer", marker, f, derived)
                    if key in self._seen_actions:
                        continue
                    self._seen_actions.add(key)
                    self._add_reach(derived)
                    self.actions.append((sorted({m, self.intern(f)}), [self.intern(derived)], 0.0))

    def _index(self, dead: set[int]) -> None:
        self._keep_relevant(dead)
        n = len(self.fact_id)
        self.pre_of: list[list[int]] = [[] for _ in range(n)]
        self.n_pre: list[int] = []
        self.free: list[int] = []
        for ai, (pre, _add, _cost) in enumerate(self.actions):
            self.n_pre.append(len(pre))
            for f in pre:
                self.pre_of[f].append(ai)
            if not pre:
                self.free.append(ai)
        # The facts an estimate can use: the goal and the relevant actions'
        # preconditions.  A state's other facts (a big world's rooms and walls)
        # are dropped from its abstraction, so evaluation does not seed them.
        self.used = bytearray(n)
        self.used[self.goal] = 1
        for pre, _add, _cost in self.actions:
            for f in pre:
                self.used[f] = 1
        self.eval_fid = {k: v for k, v in self.fact_id.items() if self.used[v]}
        self.eval_labels = sorted({k[2] for k in self.eval_fid if k[0] == "L"})
        # Absent-link facts by the concrete link whose absence they state.
        self.absent_fid: dict[LinkKey, int] = {(int(k[1][1:]), int(k[3][1:]), k[2]): v
                                               for k, v in self.eval_fid.items() if k[0] == "N"}
        if self.counts is not None:
            self.counts.index(self.eval_fid)
            if not self.counts.fid:
                self.counts = None

    def _keep_relevant(self, dead: set[int]) -> None:
        """Drop the relaxed actions that cannot contribute to the goal (none
        of their effects is the goal or a precondition of a relevant action):
        every estimate depends only on the others, and each evaluation of
        hmax, hadd or LM-cut then walks the mission's part of the task only."""
        adders: dict[int, list[int]] = defaultdict(list)
        for ai, (_, add, _) in enumerate(self.actions):
            if ai in dead:  # mutex.py: never applicable
                continue
            for e in add:
                adders[e].append(ai)
        relevant: set[int] = {self.goal}
        keep: set[int] = set()
        todo = [self.goal]
        while todo:
            for ai in adders.get(todo.pop(), ()):
                if ai not in keep:
                    keep.add(ai)
                    for p in self.actions[ai][0]:
                        if p not in relevant:
                            relevant.add(p)
                            todo.append(p)
        self.n_built = len(self.actions)
        self.actions = [a for ai, a in enumerate(self.actions) if ai in keep]
        self.built_groundings = set(self.grounding_of.values())
        self.relevant_groundings = {k for ai, k in self.grounding_of.items() if ai in keep}

    # -- pruning ------------------------------------------------------------
    def pruner(self, mission: Mission) -> Callable[[str, dict[str, int], State], bool] | None:
        """A test ``useful(rule, lhs binding, state)`` that is False for a step
        no plan needs: its relaxed grounding adds nothing the mission or a
        relevant grounding uses, and what it deletes no condition needs absent,
        so dropping it from any plan leaves a plan (no dearer).  None where
        the grammar's features break that argument (formulas, activation,
        hierarchical or combo rules, deleted symbols and negated links are
        handled per rule)."""
        g = self.grammar
        rules = list(g.rules.values())
        if mission.precondition is not None or any(
                isinstance(r, ComboRule) or r.activates or r.dormant or r.hierarchical
                or r.precondition is not None or (isinstance(r, Rule) and r.effect is not None) for r in rules):
            return None
        negated = {l.label for l in mission.pattern.links if l.negated}
        for r in rules:
            assert isinstance(r, Rule)
            negated |= {l.label for l in (*r.lhs.links, *r.rhs.links) if l.negated}
        prunable = {r.name: r for r in rules if isinstance(r, Rule) and not r.deleted
                    and not any(lb in negated for _, _, lb in r.links_deleted)}
        relevant, built, label = self.relevant_groundings, self.built_groundings, self.label

        def useful(rule: str, binding: dict[str, int], state: State) -> bool:
            r = prunable.get(rule)
            if r is None:
                return True
            types = state.types
            key: GroundingKey = (rule, tuple(sorted((n, (label(i, types[i], state), types[i]))
                                                    for n, i in binding.items() if n in r.lhs.nodes)))
            return key in relevant or key not in built
        return useful

    # -- evaluation ---------------------------------------------------------
    def abstract(self, state: State) -> frozenset[int]:
        return frozenset(self._counts(state))

    def _counts(self, state: State) -> dict[int, int]:
        """How many concrete facts of ``state`` map to each known abstract fact."""
        fid = self.eval_fid
        types = state.types
        lab = self._labels(state)
        counts: dict[int, int] = {}
        get = counts.get
        for i, t in types.items():
            f = fid.get(("T", lab[i], t))
            if f is not None:
                counts[f] = get(f, 0) + 1
        for s, d, l in state.links:
            f = fid.get(("L", lab[s], l, lab[d]))
            if f is not None:
                counts[f] = get(f, 0) + 1
        links = state.links
        for key, f in self.absent_fid.items():
            if key not in links:
                counts[f] = 1
        if self.counts is not None:
            for f in self.counts.facts(state, self.origin_label):
                counts[f] = 1
        return counts

    def _child_facts(self, parent: State, state: State) -> frozenset[int]:
        """The abstraction of ``state``, from that of ``parent`` and their difference."""
        fid = self.eval_fid
        consts = self.consts
        pt, ct = parent.types, state.types
        counts = dict(self._parent_counts(parent))
        po, co = (parent.origin, state.origin) if self.origins else (_NONE, _NONE)
        ol = self.origin_label

        def lab_p(i: int, t: str) -> str:
            return f"#{i}" if i in consts else (ol(po[i]) if i in po else t)

        def lab_c(i: int, t: str) -> str:
            return f"#{i}" if i in consts else (ol(co[i]) if i in co else t)

        get = counts.get
        t_gone: Collection[tuple[int, str]]
        t_new: Collection[tuple[int, str]]
        changed = state.type_changes(parent)
        t_gone = [(i, pt[i]) for i in changed if i in pt and ct.get(i) != pt[i]]
        t_new = [(i, ct[i]) for i in changed if i in ct and pt.get(i) != ct[i]]
        clinks = state.links
        added, removed = state.link_changes(parent)
        if t_gone or t_new:
            # A kept symbol whose label changes (retyped, not a constant) moves
            # all its links from one abstract node to another.
            moved = {i for i, _ in t_gone if i in ct and i not in consts and i not in po}
            if moved:
                extra = self._links_of(parent, moved)
                removed = removed | extra
                added = added | (extra & clinks)
            for i, t in t_gone:
                f = fid.get(("T", lab_p(i, t), t))
                if f is not None:
                    k = counts[f] - 1
                    if k:
                        counts[f] = k
                    else:
                        del counts[f]
            for i, t in t_new:
                f = fid.get(("T", lab_c(i, t), t))
                if f is not None:
                    counts[f] = get(f, 0) + 1
        for s, d, l in removed:
            f = fid.get(("L", lab_p(s, pt[s]), l, lab_p(d, pt[d])))
            if f is not None:
                k = counts[f] - 1
                if k:
                    counts[f] = k
                else:
                    del counts[f]
        for s, d, l in added:
            f = fid.get(("L", lab_c(s, ct[s]), l, lab_c(d, ct[d])))
            if f is not None:
                counts[f] = get(f, 0) + 1
        absent = self.absent_fid
        if absent:
            for key in removed:
                if (f := absent.get(key)) is not None:
                    counts[f] = 1
            for key in added:
                if (f := absent.get(key)) is not None:
                    counts.pop(f, None)
        if self.counts is not None and (t_gone or t_new or removed or added):
            for f in self.counts.fid.values():
                counts.pop(f, None)
            for f in self.counts.facts(state, self.origin_label):
                counts[f] = 1
        # Children are usually expanded soon: keep their counts for a while.
        recent = self._recent
        recent[id(state)] = (state, counts)
        if len(recent) > RECENT_COUNTS:
            del recent[next(iter(recent))]
        return frozenset(counts)

    def _links_of(self, state: State, symbols: Collection[int]) -> set[LinkKey]:
        """The links of ``symbols`` in ``state`` whose labels a used fact has: only those
        can change a count when the symbols' labels change (not every link of the state)."""
        out, inc = state.out, state.inc
        links: set[LinkKey] = set()
        for i in symbols:
            for l in self.eval_labels:
                links.update((i, d, l) for d in out.get((i, l), ()))
                links.update((s, i, l) for s in inc.get((i, l), ()))
        return links

    def _parent_counts(self, parent: State) -> dict[int, int]:
        if self._pc_state is not parent:
            self._pc_state = parent
            kept = self._recent.pop(id(parent), None)
            if kept is not None and kept[0] is parent:
                c = kept[1]
                self._pc = c if isinstance(c, dict) else _with_delta(*c)
            else:
                self._pc = self._counts(parent)
            self._pf = frozenset(self._pc)
        return self._pc

    def move_facts(self, mv: Move) -> frozenset[int] | None:
        """The abstraction of the state ``mv`` would make, from its parent's and
        the rule's change, without making the state; None where that needs the
        state (an effect, instance counts)."""
        if self.counts is not None or getattr(mv, "cr", None) is None:   # (a combo's move is applied already)
            return None
        sig = self._signature(mv) if not self.origins else None
        delta = self._deltas.get(sig) if sig is not None else None
        if delta is None:
            delta = self._move_delta(mv)
            if delta is None:
                return None
            if sig is not None:
                if len(self._deltas) > RECENT_COUNTS:
                    self._deltas.clear()
                self._deltas[sig] = delta
        pc = self._parent_counts(mv.state)
        get = pc.get
        gone = [f for f, d in delta.items() if d < 0 and get(f, 0) + d <= 0]
        new = [f for f, d in delta.items() if d > 0 and not get(f, 0)]
        # The child's counts only if it is built later (``applied``): the parent's and the delta.
        recent = self._recent
        recent[id(mv)] = (mv, (pc, delta))
        if len(recent) > RECENT_COUNTS:
            del recent[next(iter(recent))]
        return self._pf.difference(gone).union(new) if gone or new else self._pf

    def _move_delta(self, mv: Move) -> dict[int, int] | None:
        """How the counts of ``mv``'s child differ from its parent's (fact -> change),
        from the rule's change (``Move.change``); None where that needs the state."""
        if self._probe is None:
            self._probe = sorted({*self.eval_labels, *(k[2] for k in self.absent_fid)})
        ch = mv.change(self._probe)
        if ch is None:
            return None
        parent = mv.state
        fid, consts = self.eval_fid, self.consts
        pt = parent.types
        po = parent.origin if self.origins else _NONE
        ol = self.origin_label
        delta: dict[int, int] = {}
        get = delta.get
        ct: dict[int, str] = {}     # the child's types where they differ
        co: dict[int, Origin] = ch.origin if self.origins else _NONE

        def lab_p(i: int) -> str:
            return f"#{i}" if i in consts else (ol(po[i]) if i in po else pt[i])

        def lab_c(i: int) -> str:
            if i in consts:
                return f"#{i}"
            o = co.get(i) or po.get(i)
            return ol(o) if o is not None else ct.get(i) or pt[i]

        def add(f: int | None, d: int) -> None:
            if f is not None:
                delta[f] = get(f, 0) + d

        removed, added = ch.removed, ch.added
        moved = [i for i, _, _ in ch.retyped if i not in consts and i not in po]
        if moved:
            # A retyped type-labelled symbol moves its links to another abstract node.
            extra = self._links_of(parent, moved) - removed
            removed = removed | extra
            added = added | extra
        for i, t in ch.deleted:
            add(fid.get(("T", lab_p(i), t)), -1)
        for i, old, _ in ch.retyped:
            add(fid.get(("T", lab_p(i), old)), -1)
        for s, d, l in removed:
            add(fid.get(("L", lab_p(s), l, lab_p(d))), -1)
        gone = {i for i, _ in ch.deleted}
        for i, t in ch.created:
            ct[i] = t
        for i, _, t in ch.retyped:
            ct[i] = t
        for i, t in ch.created:
            add(fid.get(("T", lab_c(i), t)), 1)
        for i, _, t in ch.retyped:
            add(fid.get(("T", lab_c(i), t)), 1)
        for s, d, l in added:
            if s not in gone and d not in gone:
                add(fid.get(("L", lab_c(s), l, lab_c(d))), 1)
        absent = self.absent_fid
        if absent:      # "no link k": present (1) exactly while k is absent
            for key in removed:
                add(absent.get(key), 1)
            for key in added:
                add(absent.get(key), -1)
        return {f: d for f, d in delta.items() if d}

    def _signature(self, mv: Move) -> tuple[str, tuple[object, ...], tuple[bool, ...]] | None:
        """What the change of ``mv``'s child's counts depends on, where symbols are
        labelled by type (no origins): the rule, the labels of the symbols its edits
        touch, and which of the links it deletes or creates the parent has.  None
        where more counts (a retyped symbol labelled by type moves all its links; a
        deleted one loses them)."""
        cr = mv.cr
        if cr.name not in self._sig_spec:
            self._sig_spec[cr.name] = _signature_spec(cr)
        spec = self._sig_spec[cr.name]
        if spec is None:
            return None
        nodes, retyped, links = spec
        consts, pt, b = self.consts, mv.state.types, mv.match
        labs: list[object] = []
        for n in nodes:
            i = b[n]
            if i in consts:
                labs.append((i, pt[i]))
            elif n in retyped:
                return None
            else:
                labs.append(pt[i])
        plinks = mv.state.links
        return (cr.name, tuple(labs), tuple((b[s], b[d], l) in plinks for s, d, l in links))

    def applied(self, mv: Move, state: State) -> None:
        """``state`` is what ``mv`` made: keep the counts ``move_facts`` found for it."""
        kept = self._recent.pop(id(mv), None)
        if kept is not None and kept[0] is mv:
            self._recent[id(state)] = (state, kept[1])

    def move_value(self, which: str, mv: Move) -> float | None:
        """``which`` ("hmax", "lmcut", "hff") of the state ``mv`` would make, or
        None where that needs the state (``move_facts``)."""
        facts = self.move_facts(mv)
        if facts is None:
            return None
        if which == "lmcut":
            return self._lmcut_of(facts)
        if which == "hff":
            return self._hff_of(facts)
        return self._value(facts, which == "hmax")

    def __call__(self, state: State) -> tuple[float, float]:
        """(hmax, hadd) of ``state``; inf when the mission is unreachable even relaxed."""
        facts = self.abstract(state)
        return (self._value(facts, True), self._value(facts, False))

    def hmax(self, state: State, parent: State | None = None) -> float:
        """hmax of ``state`` (``parent``, a state it was generated from, speeds up the abstraction)."""
        facts = self.abstract(state) if parent is None else self._child_facts(parent, state)
        return self._value(facts, True)

    def lmcut(self, state: State, parent: State | None = None) -> float:
        """LM-cut of ``state``: admissible, at least hmax, usually far stronger."""
        facts = self.abstract(state) if parent is None else self._child_facts(parent, state)
        return self._lmcut_of(facts)

    def _lmcut_of(self, facts: frozenset[int]) -> float:
        v = self._clm.get(facts)
        if v is None:
            if self._adders is None:
                self._adders = adders_of(self.actions, self.n_facts)
            v = self._clm[facts] = lmcut(self.actions, self.pre_of, self._adders, facts, self.goal, self.free)
        return v

    def hadd(self, state: State, parent: State | None = None) -> float:
        facts = self.abstract(state) if parent is None else self._child_facts(parent, state)
        return self._value(facts, False)

    def hff(self, state: State, parent: State | None = None) -> float:
        """The cost of a relaxed plan (FF): each action of it counted once, so
        shared sub-goals (the rooms on the way) are not paid again per goal
        fact as in hadd.  Inadmissible; for the fast search."""
        facts = self.abstract(state) if parent is None else self._child_facts(parent, state)
        return self._hff_of(facts)

    def _hff_of(self, facts: frozenset[int]) -> float:
        v = self._cff.get(facts)
        if v is None:
            v = self._cff[facts] = self._relaxed_plan(facts)
        return v

    def _relaxed_plan(self, facts: frozenset[int]) -> float:
        """FF: hadd's Dijkstra, keeping each fact's cheapest achiever, then the plan
        those achievers form backwards from the goal.  The state's facts, which cost
        nothing, come out first without the heap, in id order (as from a heap of
        (cost, fact): ties decide the achievers), merged with whatever else costs
        nothing; then the rest by cost."""
        n = self.n_facts
        cost = [inf] * n
        best = [-1] * n
        done = [False] * n
        actions, goal, pre_of = self.actions, self.goal, self.pre_of
        unsat = list(self.n_pre)
        acc = [0.0] * len(actions)
        push, pop = heapq.heappush, heapq.heappop
        for f in facts:
            cost[f] = 0.0
        heap: list[tuple[float, int]] = []
        zh: list[int] = []  # facts found to cost nothing (free achievers), by id
        for ai in self.free:
            _, add, c = actions[ai]
            for e in add:
                if c < cost[e]:
                    cost[e] = c
                    best[e] = ai
                    zh.append(e) if c == 0.0 else heap.append((c, e))
        heapq.heapify(heap)
        heapq.heapify(zh)
        zero = sorted(facts)
        i, nz = 0, len(zero)
        while True:
            if zh and (i == nz or zh[0] < zero[i]):
                f = pop(zh)
            elif i < nz:
                f = zero[i]
                i += 1
            else:
                break
            if done[f]:
                continue
            done[f] = True
            if f == goal:
                return 0.0
            for ai in pre_of[f]:
                u = unsat[ai] = unsat[ai] - 1
                if u == 0:      # (its preconditions cost nothing: acc is 0)
                    _, add, c0 = actions[ai]
                    for e in add:
                        if c0 < cost[e]:
                            cost[e] = c0
                            best[e] = ai
                            push(zh, e) if c0 == 0.0 else push(heap, (c0, e))
        while heap:
            c, f = pop(heap)
            if done[f]:
                continue
            done[f] = True
            if f == goal:
                break
            for ai in pre_of[f]:
                a = acc[ai] = acc[ai] + c
                u = unsat[ai] = unsat[ai] - 1
                if u == 0:
                    _, add, c0 = actions[ai]
                    nc = a + c0
                    for e in add:
                        if nc < cost[e]:
                            cost[e] = nc
                            best[e] = ai
                            push(heap, (nc, e))
        else:
            return inf
        chosen: set[int] = set()
        todo = [goal]
        seen = set(facts)
        total = 0.0
        while todo:
            f = todo.pop()
            if f in seen:
                continue
            seen.add(f)
            ai = best[f]
            if ai < 0 or ai in chosen:
                continue
            chosen.add(ai)
            pre, _, c0 = actions[ai]
            total += c0
            todo.extend(pre)
        return total

    def _value(self, facts: frozenset[int], use_max: bool) -> float:
        cache = self._cmax if use_max else self._cadd
        v = cache.get(facts)
        if v is None:
            v = cache[facts] = self._hmax_solve(facts) if use_max else self._solve(facts, False)
        return v

    def _hmax_solve(self, facts: frozenset[int]) -> float:
        """``_solve`` for hmax alone, leaner: facts come out in order of cost, so an
        action's last precondition to come out is its dearest (no running max); and
        those that cost nothing (the state's) come out first, without the heap."""
        n = self.n_facts
        cost = [inf] * n
        for f in facts:
            cost[f] = 0.0
        unsat = list(self.n_pre)
        actions, goal, pre_of = self.actions, self.goal, self.pre_of
        push, pop = heapq.heappush, heapq.heappop
        heap: list[tuple[float, int]] = []
        free = list(facts)
        for ai in self.free:
            _, add, c = actions[ai]
            for e in add:
                if c < cost[e]:
                    cost[e] = c
                    free.append(e) if c == 0.0 else push(heap, (c, e))
        done = [False] * n
        for f in free:     # (grows while it is read: what costs nothing more)
            if done[f]:
                continue
            done[f] = True
            if f == goal:
                return 0.0
            for ai in pre_of[f]:
                u = unsat[ai] - 1
                unsat[ai] = u
                if u == 0:
                    _, add, c0 = actions[ai]
                    for e in add:
                        if c0 < cost[e]:
                            cost[e] = c0
                            free.append(e) if c0 == 0.0 else push(heap, (c0, e))
        while heap:
            c, f = pop(heap)
            if done[f]:
                continue
            done[f] = True
            if f == goal:
                return c
            for ai in pre_of[f]:
                u = unsat[ai] - 1
                unsat[ai] = u
                if u == 0:
                    _, add, c0 = actions[ai]
                    nc = c + c0
                    for e in add:
                        if nc < cost[e]:
                            cost[e] = nc
                            push(heap, (nc, e))
        return inf

    def _solve(self, facts: frozenset[int], use_max: bool) -> float:
        """Generalised Dijkstra over the relaxed task: hmax (max of the
        preconditions' costs) or hadd (their sum)."""
        cost = [inf] * self.n_facts
        heap: list[tuple[float, int]] = []
        for f in facts:
            cost[f] = 0.0
            heap.append((0.0, f))
        heapq.heapify(heap)
        unsat = list(self.n_pre)
        acc = [0.0] * len(self.actions)
        actions = self.actions
        goal = self.goal
        pre_of = self.pre_of
        push, pop = heapq.heappush, heapq.heappop
        for ai in self.free:
            _, add, c = actions[ai]
            for e in add:
                if c < cost[e]:
                    cost[e] = c
                    push(heap, (c, e))
        done = [False] * self.n_facts
        while heap:
            c, f = pop(heap)
            if done[f]:
                continue
            done[f] = True
            if f == goal:
                return c
            for ai in pre_of[f]:
                a = acc[ai]
                if use_max:
                    if c > a:
                        acc[ai] = a = c
                else:
                    acc[ai] = a = a + c
                u = unsat[ai] - 1
                unsat[ai] = u
                if u == 0:
                    _, add, c0 = actions[ai]
                    nc = a + c0
                    for e in add:
                        if nc < cost[e]:
                            cost[e] = nc
                            push(heap, (nc, e))
        return inf

