"""The native planner: search over graphs, no grounding.

``plan(grammar, world, mission)`` returns a ``PlanResult`` whose ``status``
tells the outcomes apart: SOLVED, UNSOLVABLE (the search space was
exhausted), TIMEOUT, CANCELLED.  Bad input raises (``MissionError``,
``GrammarError``) before any search.

Modes: ``optimal`` is A* with the admissible LM-cut heuristic (plans of
least total cost); ``fast`` is A* on the inadmissible hadd (good plans, far
fewer expansions).
States are compared up to renaming of created symbols (``State.key``), so
rules that create symbols do not blow the search up, and there is no cap on
how many symbols a plan may create.  Hierarchical rules plan as single steps;
``decompose`` then plans each one's effect with the other rules.
"""

from __future__ import annotations

import heapq
import itertools
import threading
import time
from dataclasses import dataclass, field
from enum import Enum
from math import inf

from .grammar import Grammar, Mission, Pattern, PatternLink, PatternNode
from .heuristic import RelaxedHeuristic
from .matching import Matcher
from .model import WorldModel
from .rewrite import Engine, Step
from .state import State


class Status(str, Enum):
    SOLVED = "solved"
    UNSOLVABLE = "unsolvable"
    TIMEOUT = "timeout"
    CANCELLED = "cancelled"


class MissionError(ValueError):
    """The mission cannot be posed on this world (e.g. a missing constant)."""


@dataclass
class PlanResult:
    status: Status
    steps: list[Step] = field(default_factory=list)
    cost: float = 0.0
    seconds: float = 0.0
    expanded: int = 0
    generated: int = 0
    message: str = ""

    @property
    def solved(self) -> bool:
        return self.status is Status.SOLVED

    def to_dict(self) -> dict:
        return {"status": self.status.value, "plan": [s.to_dict() for s in self.steps], "cost": self.cost,
                "seconds": self.seconds, "expanded": self.expanded, "message": self.message}


class Goal:
    """A mission compiled for a given world: test a state for achievement."""

    def __init__(self, grammar: Grammar, mission: Mission, initial: State):
        consts = mission.constants
        for name, sid in consts.items():
            if sid not in initial.types:
                raise MissionError(f"{mission.source}: mission constant {sid} is not a symbol of the world")
            want = mission.pattern.nodes[name].type
            if not grammar.types.known(want):
                raise MissionError(f"{mission.source}: mission node {name} has unknown type '{want}'")
        for n in mission.pattern.nodes.values():
            if not grammar.types.known(n.type):
                raise MissionError(f"{mission.source}: mission node '{n.name}' has unknown type '{n.type}'")
        self.fixed = consts
        self.matcher = Matcher(mission.pattern, grammar.types, frozenset(consts), mission.precondition)

    def match(self, state: State):
        return self.matcher.first(state, self.fixed)

    def __call__(self, state: State) -> bool:
        return self.match(state) is not None


def plan(grammar: Grammar, world: WorldModel | State, mission: Mission, mode: str = "optimal",
         time_limit: float | None = None, cancel: threading.Event | None = None,
         decompose: bool = True, engine: Engine | None = None) -> PlanResult:
    t0 = time.perf_counter()
    start = world if isinstance(world, State) else State.from_model(world)
    engine = engine or Engine.for_grammar(grammar)
    goal = Goal(grammar, mission, start)
    h = RelaxedHeuristic.cached(grammar, mission, start, distinct="auto")
    deadline = None if time_limit is None else t0 + time_limit
    hierarchical = decompose and any(r.hierarchical and r.active for r in grammar.rules.values())
    if not hierarchical:
        result = search(engine, start, goal, h, mode, deadline, cancel)
    else:
        # Hierarchical rules are a shortcut: plan with them and decompose, in
        # part of the time; if that fails, plan with the concrete rules alone.
        share = t0 + (time_limit * HIERARCHY_SHARE if time_limit is not None else HIERARCHY_BUDGET)
        result = search(engine, start, goal, h, mode, share, cancel)
        if result.solved and any(s.hierarchical for s in result.steps):
            result = _decompose(engine, start, result, goal, h, mode, share, cancel)
        if not result.solved and result.status is not Status.CANCELLED:
            expanded = result.expanded
            concrete = RelaxedHeuristic.cached(grammar, mission, start, distinct="auto", hierarchical=False)
            result = search(engine, start, goal, concrete, mode, deadline, cancel, include_hierarchical=False)
            result.expanded += expanded
            if result.solved:
                result.message = "planned without hierarchical rules (their decomposition failed)"
    result.seconds = time.perf_counter() - t0
    return result


HIERARCHY_SHARE = 0.5    # of the time limit, for planning with hierarchical rules and decomposing
HIERARCHY_BUDGET = 10.0  # seconds for that when there is no time limit


def search(engine: Engine, start: State, goal, h, mode: str, deadline: float | None,
           cancel: threading.Event | None, active_only: bool = True,
           include_hierarchical: bool = True, forbidden: set | None = None) -> PlanResult:
    if mode not in ("optimal", "fast"):
        raise ValueError(f"unknown planning mode '{mode}' (use 'optimal' or 'fast')")
    optimal = mode == "optimal"
    tie = itertools.count()
    # One number per state: LM-cut for the optimal search, hadd for the fast one.
    admissible = OPTIMAL_HEURISTIC if len(getattr(h, "actions", ())) <= LMCUT_MAX_ACTIONS else "hmax"
    hfun = getattr(h, admissible if optimal else "hadd", None)
    if hfun is None:
        idx = 0 if optimal else 1
        hfun = lambda s, parent=None: h(s)[idx]  # noqa: E731
    h0 = hfun(start)
    if h0 == inf:
        return PlanResult(Status.UNSOLVABLE, message="the mission is unreachable even ignoring deletions")
    # Entries: (priority, -g or g tie-break, counter, g, state, parent-entry, step)
    parents: dict = {start.key(): (None, None, 0.0)}
    best_g = {start.key(): 0.0}
    open_: list = [(_prio(optimal, 0.0, h0), 0.0, next(tie), 0.0, start)]
    expanded = generated = 0
    while open_:
        _, _, _, g, st = heapq.heappop(open_)
        k = st.key()
        if g > best_g.get(k, inf):
            continue
        if goal(st):
            return PlanResult(Status.SOLVED, _path(parents, k), g, expanded=expanded, generated=generated)
        expanded += 1
        if expanded & 63 == 0:
            if cancel is not None and cancel.is_set():
                return PlanResult(Status.CANCELLED, expanded=expanded, generated=generated,
                                  message="planning was cancelled")
            if deadline is not None and time.perf_counter() > deadline:
                return PlanResult(Status.TIMEOUT, expanded=expanded, generated=generated,
                                  message="the time limit was reached")
        for step, nxt, cost in engine.successors(st, active_only, include_hierarchical):
            generated += 1
            if forbidden and step.hierarchical and _step_key(engine, step) in forbidden:
                continue
            ng = g + cost
            nk = nxt.key()
            if ng >= best_g.get(nk, inf):
                continue
            hv = hfun(nxt, st)
            if hv == inf:
                continue
            best_g[nk] = ng
            parents[nk] = (k, step, ng)
            heapq.heappush(open_, (_prio(optimal, ng, hv), -ng if not optimal else -ng, next(tie), ng, nxt))
    return PlanResult(Status.UNSOLVABLE, expanded=expanded, generated=generated,
                      message="no sequence of active rules reaches the mission (search space exhausted)")


OPTIMAL_HEURISTIC = "lmcut"  # admissible; "hmax" is cheaper per state but far weaker
LMCUT_MAX_ACTIONS = 3000     # past this many relaxed actions LM-cut costs more than it saves: hmax
FAST_WEIGHT = 1.0  # fast mode: A* on hadd (inadmissible): far fewer expansions, near-optimal plans


def _prio(optimal: bool, g: float, hv: float) -> float:
    return g + hv if optimal else g + FAST_WEIGHT * hv


def _path(parents: dict, k) -> list[Step]:
    steps = []
    while True:
        pk, step, _ = parents[k]
        if pk is None:
            break
        steps.append(step)
        k = pk
    steps.reverse()
    return steps


DECOMPOSITION_BUDGET = 2.0  # seconds for one hierarchical step before trying another plan


def _step_key(engine: Engine, step: Step):
    lhs = engine.grammar.rules[step.rule].lhs.nodes
    return (step.rule, frozenset((k, v) for k, v in step.params.items() if k in lhs))


def _decompose(engine: Engine, start: State, result: PlanResult, goal, h, mode: str, deadline,
               cancel) -> PlanResult:
    """Turn a plan with hierarchical steps into one of executable rules: for the
    first hierarchical step, plan (with the other rules) to its right-hand
    side, bound to the step's symbols; then replan the rest of the mission from
    where that leaves the world, and repeat.  A hierarchical step that cannot
    be decomposed (within DECOMPOSITION_BUDGET) is forbidden and the mission
    replanned without it."""
    out: list[Step] = []
    state, current = start, result
    expanded, generated = result.expanded, result.generated
    grammar = engine.grammar
    forbidden: set = set()
    while True:
        for step in current.steps:
            if not step.hierarchical:
                out.append(step)
                state = engine.apply_step(state, step)
                continue
            sub_mission = _outcome_pattern(grammar.rules[step.rule], step)
            sub_goal = Goal(grammar, sub_mission, state)
            sub_h = RelaxedHeuristic.cached(grammar, sub_mission, state, distinct="auto")
            budget = time.perf_counter() + DECOMPOSITION_BUDGET
            sub_deadline = budget if deadline is None else min(deadline, budget)
            sub = search(engine, state, sub_goal, sub_h, mode, sub_deadline, cancel, include_hierarchical=False)
            expanded += sub.expanded
            if sub.status is Status.CANCELLED or (deadline is not None and time.perf_counter() > deadline):
                return PlanResult(Status.CANCELLED if sub.status is Status.CANCELLED else Status.TIMEOUT, out,
                                  expanded=expanded, generated=generated,
                                  message=f"stopped while decomposing hierarchical step {step}")
            if not sub.solved:
                forbidden.add(_step_key(engine, step))
                break
            for s in sub.steps:
                out.append(Step(s.rule, s.params, False, parent=step.rule))
                state = engine.apply_step(state, s)
            break
        else:
            cost = sum(engine.cost_of(s.rule) for s in out)
            return PlanResult(Status.SOLVED, out, cost, expanded=expanded, generated=generated)
        current = search(engine, state, goal, h, mode, deadline, cancel, forbidden=forbidden)
        expanded += current.expanded
        generated += current.generated
        if not current.solved:
            return PlanResult(current.status, out, expanded=expanded, generated=generated,
                              message=current.message)


def _outcome_pattern(rule, step: Step) -> Mission:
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
