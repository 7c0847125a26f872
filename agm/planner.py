"""The native planner: search over graphs, no grounding.

``plan(grammar, world, mission)`` returns a ``PlanResult`` whose ``status``
tells the outcomes apart: SOLVED, UNSOLVABLE (the search space was
exhausted), BOUND (no plan within the growth bound), TIMEOUT, CANCELLED.  Bad input raises (``MissionError``,
``GrammarError``) before any search.

Modes: ``optimal`` is A* with the admissible LM-cut heuristic (plans of
least total cost); ``fast`` is weighted A* on the inadmissible FF estimate (good plans, far
fewer expansions).
States are compared up to renaming of created symbols (``State.key``), so
rules that create symbols do not blow the search up.  World growth is bounded
(``max_new_symbols``), so that the outcome says which bound was hit: UNSOLVABLE is a proof, BOUND and TIMEOUT
are not.  Hierarchical rules plan as single steps; when the first step is
hierarchical it is decomposed into the concrete rules, as the original does.
"""

from __future__ import annotations

import heapq
import itertools
import threading
import time
from collections.abc import Callable, Collection
from math import inf
from typing import Protocol, TypedDict, Unpack

from . import collector
from .grammar import ComboRule, Grammar, Mission, Pattern, PatternLink, PatternNode, Rule
from .heuristic import RelaxedHeuristic
from .mission import Goal, pose
from .model import WorldModel
from .plans import PlanResult, Status, Step
from .rewrite import Engine, Move
from .state import State, StateIds

MAX_NEW_SYMBOLS = 64  # default bound on world growth; the original AGM's was 5

# A hierarchical step up to the ids it creates: (rule, its LHS bindings).
StepKey = tuple[str, frozenset[tuple[str, int]]]


class Heuristic(Protocol):
    """What ``search`` needs of a heuristic: ``h(state) -> (hmax, hadd)``.
    ``lmcut``, ``hmax`` and ``hadd`` methods (``RelaxedHeuristic``'s), when
    present, are used instead, with the parent state as a hint."""

    def __call__(self, state: State, /) -> tuple[float, float]: ...


class _HFun(Protocol):
    def __call__(self, state: State, parent: State | None = None, /) -> float: ...


class _SearchOptions(TypedDict, total=False):
    """``search``'s options that ``bounded`` passes on."""
    active_only: bool
    include_hierarchical: bool
    forbidden: set[StepKey] | None
    useful: Callable[[str, dict[str, int], State], bool] | None


def plan(grammar: Grammar, world: WorldModel | State, mission: Mission | Goal, mode: str = "optimal",
         time_limit: float | None = None, cancel: threading.Event | None = None,
         decompose: bool = True, engine: Engine | None = None,
         max_new_symbols: int = MAX_NEW_SYMBOLS) -> PlanResult:
    """Plan ``mission`` from ``world``.  Plans never grow the world by more
    than ``max_new_symbols`` symbols above its size at the start, so that a
    mission with no plan within that bound answers BOUND, and UNSOLVABLE only
    when the space was exhausted with no bound in the way.  ``mission`` may be
    a Goal already posed on ``world`` (the runtime poses it once per request)."""
    t0 = time.perf_counter()
    with collector.paused():
        start = world if isinstance(world, State) else State.from_model(world)
        engine = engine or Engine.for_grammar(grammar)
        goal = pose(grammar, mission, start)
        h = RelaxedHeuristic.cached(grammar, goal.mission, start, distinct="auto")
        deadline = None if time_limit is None else t0 + time_limit
        # Steps no plan needs (relaxed relevance) are never generated: complete and optimal still.
        useful = h.pruner(goal.mission)
        result = bounded(engine, start, goal, h, mode, deadline, cancel, max_new_symbols, useful=useful)
        if decompose and result.solved and result.steps and result.steps[0].hierarchical:
            result = _decompose_first(engine, start, result, goal, h, mode, deadline, cancel, max_new_symbols)
    result.seconds = time.perf_counter() - t0
    return result


def deadline_passed(deadline: float | None) -> bool:
    return deadline is not None and time.perf_counter() > deadline


def bounded(engine: Engine, start: State, goal: Callable[[State], bool], h: Heuristic, mode: str,
            deadline: float | None, cancel: threading.Event | None, max_new_symbols: int = MAX_NEW_SYMBOLS,
            **kw: Unpack[_SearchOptions]) -> PlanResult:
    """``search`` with world growth bounded by ``max_new_symbols``: an
    exhausted space is UNSOLVABLE only if the bound cut nothing off, BOUND
    otherwise."""
    res, cut_f = search(engine, start, goal, h, mode, deadline, cancel, max_growth=max_new_symbols, **kw)
    if cut_f is None:
        return res
    if res.status is Status.UNSOLVABLE:
        return PlanResult(Status.BOUND, expanded=res.expanded, generated=res.generated,
                          message=f"no plan adds at most {max_new_symbols} symbols to the world "
                                  f"(bound reached: max_new_symbols)")
    if res.solved and mode == "optimal" and cut_f < res.cost - 1e-9:
        res.message = f"optimal among plans that add at most {max_new_symbols} symbols to the world"
    return res


def search(engine: Engine, start: State, goal: Callable[[State], bool], h: Heuristic, mode: str, deadline: float | None,
           cancel: threading.Event | None, active_only: bool = True,
           include_hierarchical: bool = True, forbidden: set[StepKey] | None = None,
           max_growth: int | None = None,
           useful: Callable[[str, dict[str, int], State], bool] | None = None) -> tuple[PlanResult, float | None]:
    """A* (optimal: LM-cut or hmax; fast: FF).  States with more than ``max_growth``
    symbols above the start's count are cut; returns the result and the least
    f of a cut state (None when nothing was cut)."""
    if mode not in ("optimal", "fast"):
        raise ValueError(f"unknown planning mode '{mode}' (use 'optimal' or 'fast')")
    optimal = mode == "optimal"
    tie = itertools.count()
    # One number per state: LM-cut (or hmax) for the optimal search, FF for the fast one.
    admissible = OPTIMAL_HEURISTIC if len(getattr(h, "actions", ())) <= LMCUT_MAX_ACTIONS else "hmax"
    hm_f: _HFun | None = getattr(h, "hmax", None)
    lm_f: _HFun | None = getattr(h, "lmcut", None)
    # LM-cut costs several hmax passes per state; it pays only where it sees more
    # than hmax (independent sub-goals).  Both are admissible: plans are optimal either way.
    if optimal and admissible == "lmcut" and hm_f is not None and lm_f is not None:
        # hmax <= LM-cut <= h+ <= FF: where FF's relaxed plan costs no more than hmax,
        # all four are equal at the start, and one Dijkstra settles it without LM-cut's.
        ff_f: _HFun | None = getattr(h, "hff", None)
        hm0 = hm_f(start)
        if (ff_f is not None and ff_f(start) <= hm0 + 1e-9) or lm_f(start) <= LMCUT_GAIN * hm0:
            admissible = "hmax"
    hfun: _HFun | None = getattr(h, admissible if optimal else FAST_HEURISTIC, None)
    if hfun is None:
        idx = 0 if optimal else 1

        def from_call(s: State, parent: State | None = None, /) -> float:
            return h(s)[idx]
        hfun = from_call
    h0 = hfun(start)
    # A deferred child's value from its move, where the heuristic can (it is built only if it comes out again).
    which = admissible if optimal else FAST_HEURISTIC
    move_f: Callable[[str, Move], float | None] | None = getattr(h, "move_value", None)
    applied_f: Callable[[Move, State], None] | None = getattr(h, "applied", None)
    if move_f is not None and getattr(h, which, None) != hfun:
        move_f = applied_f = None
    if h0 == inf:
        return PlanResult(Status.UNSOLVABLE, message="the mission is unreachable even ignoring deletions"), None
    size_cap = None if max_growth is None else len(start.types) + max_growth
    cut_f: float | None = None
    # Entries: (priority, -g (ties: deeper first), counter, g, state, parent
    # state or None, h or None, the parent's key and the step from it); priority
    # is g + h (fast: g + FAST_WEIGHT * h).
    # The fast search evaluates h (FF) when it generates a child.  The
    # optimal one evaluates h lazily: a child waits in the open list with h
    # None and the bound max(h(parent) - cost, 0) in its priority (admissible:
    # h(parent) - cost <= h*(parent) - cost <= h*(child)), and gets its own h,
    # from the parent state's abstraction, when it comes out; if that raises
    # its f, it goes back with that h (parent None).  States never expanded
    # cost no LM-cut.  In both searches duplicates are detected when a state
    # comes out, not when it is generated: most children never come out, and a
    # state's canonical key (symmetry among created symbols) costs about what
    # FF does.
    # A state that comes out again with a smaller g is expanded again.
    ids = StateIds()   # a state's number, up to renaming of created symbols
    start_id = ids(start)
    parents: dict[int, tuple[int | None, Step | None, float]] = {}
    best_g: dict[int, float] = {}
    # The optimal search pushes a child as the move that makes it (``Move``), applied
    # only if it comes out: most never do.
    open_: list[tuple[float, float, int, float, State | Move, State | None, float | None, int | None,
                      Step | None]] = [(_prio(optimal, 0.0, h0), 0.0, next(tie), 0.0, start, None, h0, None, None)]
    expanded = generated = 0
    while open_:
        prio, _, _, g, entry, parent, hst, pk, step = heapq.heappop(open_)
        if isinstance(entry, Move):
            if hst is None and move_f is not None and (hst := move_f(which, entry)) is not None:
                # Evaluated from the move: a child whose f rises goes back unbuilt.
                if hst == inf:
                    continue
                if (p := _prio(optimal, g, hst)) > prio + 1e-9:
                    heapq.heappush(open_, (p, -g, next(tie), g, entry, None, hst, pk, None))
                    continue
            step, st = entry.apply()
            if applied_f is not None:
                applied_f(entry, st)
        else:
            st = entry
        if hst is None:
            hst = hfun(st, parent)
            if hst == inf:
                continue
            if (p := _prio(optimal, g, hst)) > prio + 1e-9:
                heapq.heappush(open_, (p, -g, next(tie), g, st, None, hst, pk, step))
                continue
        k = start_id if pk is None and step is None else ids(st)
        if g >= best_g.get(k, inf):
            continue
        best_g[k] = g
        parents[k] = (pk, step, g)
        if goal(st):
            return PlanResult(Status.SOLVED, _path(parents, k), g, expanded=expanded, generated=generated), cut_f
        expanded += 1
        # Checked at every expansion: one expansion can cost many LM-cut
        # evaluations, and a time limit must hold to a fraction of a second.
        if cancel is not None and cancel.is_set():
            return PlanResult(Status.CANCELLED, expanded=expanded, generated=generated,
                              message="planning was cancelled"), cut_f
        if deadline_passed(deadline):
            return PlanResult(Status.TIMEOUT, expanded=expanded, generated=generated,
                              message="the time limit was reached"), cut_f
        moves = list(engine.moves(st, active_only, include_hierarchical, useful, parent))
        # The fast search evaluates FF on children as it makes them, except from a
        # state with many (many interchangeable obstacles): there they wait with the
        # parent's value and are evaluated only if they come out (deferred evaluation).
        lazy = optimal or len(moves) > LAZY_CHILDREN
        for mv in moves:
            generated += 1
            cost = mv.cost
            ng = g + cost
            if lazy and not forbidden:
                hv = max(hst - cost, 0.0) if optimal else hst
                if size_cap is not None and mv.size > size_cap:
                    f = _prio(optimal, ng, hv)
                    cut_f = f if cut_f is None else min(cut_f, f)
                    continue
                heapq.heappush(open_, (_prio(optimal, ng, hv), -ng, next(tie), ng, mv, st, None, k, None))
                continue
            step, nxt = mv.apply()
            if forbidden and step.hierarchical and _step_key(engine, step) in forbidden:
                continue
            known: float | None
            if optimal:
                hv, known = max(hst - cost, 0.0), None
            else:
                # The fast search pays FF for every child, and a child's key only if it
                # comes out: a key costs about what FF does, most children never come
                # out, and FF is cached by abstract facts (a duplicate's is known).
                hv = known = hfun(nxt, st)
                if hv == inf:
                    continue
            if size_cap is not None and len(nxt.types) > size_cap:
                f = ng + hv
                cut_f = f if cut_f is None else min(cut_f, f)
                continue
            heapq.heappush(open_, (_prio(optimal, ng, hv), -ng, next(tie), ng, nxt, st, known, k, step))
    return PlanResult(Status.UNSOLVABLE, expanded=expanded, generated=generated,
                      message="no sequence of active rules reaches the mission (search space exhausted)"), cut_f


OPTIMAL_HEURISTIC = "lmcut"  # admissible; "hmax" is cheaper per state but far weaker
LMCUT_MAX_ACTIONS = 3000     # past this many relaxed actions LM-cut costs more than it saves: hmax
LMCUT_GAIN = 1.1             # ... and LM-cut only where at the start it is more than 10 % above hmax
FAST_HEURISTIC = "hff"  # fast mode: A* on the relaxed plan's cost (FF; inadmissible)
LAZY_CHILDREN = 16  # fast mode: more children than this from one state are evaluated deferred
FAST_WEIGHT = 1.25  # weighted A*: 1 wanders on logistics-like plateaus, 2 dives into symmetric sub-goals (tables)


def _prio(optimal: bool, g: float, hv: float) -> float:
    return g + hv if optimal else g + FAST_WEIGHT * hv


def _path(parents: dict[int, tuple[int | None, Step | None, float]], k: int) -> list[Step]:
    steps: list[Step] = []
    while True:
        pk, step, _ = parents[k]
        if pk is None or step is None:  # the start: both None
            break
        steps.append(step)
        k = pk
    steps.reverse()
    return steps


DECOMPOSITION_BUDGET = 2.0  # seconds for one hierarchical step before trying another plan


def _step_key(engine: Engine, step: Step) -> StepKey:
    rule = engine.grammar.rules[step.rule]
    lhs: Collection[str]
    if isinstance(rule, ComboRule):  # a combo binds its parts' variables, as "alias.var"
        lhs = {f"{p.alias}.{v}" for p in rule.parts for v in engine.compiled[p.rule].rule.lhs.nodes}
    else:
        lhs = rule.lhs.nodes
    return (step.rule, frozenset((k, v) for k, v in step.params.items() if k in lhs))


def _decompose_first(engine: Engine, start: State, result: PlanResult, goal: Goal, h: Heuristic, mode: str,
                     deadline: float | None, cancel: threading.Event | None, max_new_symbols: int) -> PlanResult:
    """As the original AGM: when the plan's first step is hierarchical, plan
    (with the concrete rules) to its right-hand side bound to the step's
    symbols, and replan the rest of the mission from where that leaves the
    world; later hierarchical steps stay abstract until they come first (the
    executive replans after every change).  A first step that cannot be
    decomposed (within DECOMPOSITION_BUDGET) is forbidden and the mission
    replanned without it; so is a hierarchical combo rule, which has no
    right-hand side to plan to."""
    grammar = engine.grammar
    expanded, generated = result.expanded, result.generated
    forbidden: set[StepKey] = set()
    current = result
    while True:
        step = current.steps[0]
        rule = grammar.rules[step.rule]
        if isinstance(rule, Rule):
            sub_mission = _outcome_pattern(rule, step)
            sub_goal = Goal(grammar, sub_mission, start)
            # The decomposition uses the concrete rules only: so does its heuristic.
            sub_h = RelaxedHeuristic.cached(grammar, sub_mission, start, distinct="auto", hierarchical=False)
            budget = time.perf_counter() + DECOMPOSITION_BUDGET
            sub_deadline = budget if deadline is None else min(deadline, budget)
            sub = bounded(engine, start, sub_goal, sub_h, mode, sub_deadline, cancel, max_new_symbols,
                            include_hierarchical=False)
            expanded += sub.expanded
            generated += sub.generated
            if sub.status is Status.CANCELLED or deadline_passed(deadline):
                return PlanResult(Status.CANCELLED if sub.status is Status.CANCELLED else Status.TIMEOUT,
                                  expanded=expanded, generated=generated,
                                  message=f"stopped while decomposing hierarchical step {step}")
            if sub.solved and sub.steps:
                head = [Step(s.rule, s.params, False, parent=step.rule) for s in sub.steps]
                state = replay(engine, start, head)
                rest = bounded(engine, state, goal, h, mode, deadline, cancel, max_new_symbols)
                expanded += rest.expanded
                generated += rest.generated
                if rest.solved:
                    steps = head + rest.steps
                    cost = sum(engine.cost_of(s.rule) for s in steps)
                    return PlanResult(Status.SOLVED, steps, cost, expanded=expanded, generated=generated)
                if rest.status in (Status.TIMEOUT, Status.CANCELLED):
                    return PlanResult(rest.status, expanded=expanded, generated=generated, message=rest.message)
        forbidden.add(_step_key(engine, step))
        current = bounded(engine, start, goal, h, mode, deadline, cancel, max_new_symbols, forbidden=forbidden)
        expanded += current.expanded
        generated += current.generated
        if not current.solved or not current.steps or not current.steps[0].hierarchical:
            current.expanded, current.generated = expanded, generated
            return current


def _outcome_pattern(rule: Rule, step: Step) -> Mission:
    """A hierarchical rule's RHS as a mission: kept symbols are the step's
    constants, created ones variables, and links it deletes must be absent."""
    kept = set(rule.kept)
    name = {n: (str(step.params[n]) if n in kept else n) for n in rule.rhs.nodes}
    p = Pattern({name[n]: PatternNode(name[n], node.type) for n, node in rule.rhs.nodes.items()},
                [PatternLink(name[l.src], name[l.dst], l.label, l.negated) for l in rule.rhs.links])
    for s, d, l in rule.links_deleted:
        if s in kept and d in kept and not any(x.key == (name[s], name[d], l) for x in p.links):
            p.links.append(PatternLink(name[s], name[d], l, True))
    return Mission(p, source=f"outcome of hierarchical rule {rule.name}")


def replay(engine: Engine, start: State, steps: list[Step]) -> State:
    """Apply plan steps in order."""
    state = start
    for s in steps:
        state = engine.apply_step(state, s)
    return state
