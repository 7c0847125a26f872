"""The relaxed heuristic's refinements (absent links between constants, nested
origins, instance counts, relevance pruning): each keeps the optimal search
optimal, and each sees more than before."""

import heapq
import math

import pytest
from conftest import rooms_case, tables_case

from agm.heuristic import RelaxedHeuristic
from agm.mission import pose
from agm.planner import plan, replay, search
from agm.plans import Status
from agm.rewrite import Engine, Move
from agm.state import State

CASES = {"rooms-3": lambda: rooms_case(3), "tables-2": lambda: tables_case(2), "tables-3": lambda: tables_case(3),
         "every-room-2": lambda: rooms_case(2, every=True)}


def _heuristic(g, w, m):
    start = State.from_model(w)
    goal = pose(g, m, start)
    return start, goal, RelaxedHeuristic(g, goal.mission, start, distinct="auto")


@pytest.mark.parametrize("case", sorted(CASES))
def test_estimates_never_exceed_the_cost_left_along_an_optimal_plan(case):
    g, w, m = CASES[case]()
    res = plan(g, w, m)
    assert res.solved
    start, _, h = _heuristic(g, w, m)
    engine = Engine.for_grammar(g)
    state, left = start, res.cost
    for step in res.steps:
        assert h.hmax(state) <= h.lmcut(state) <= left + 1e-9, (case, step)
        state = engine.apply_step(state, step)
        left -= engine.cost_of(step.rule)
    assert left == pytest.approx(0) and h.lmcut(state) == 0


@pytest.mark.parametrize("case", sorted(CASES))
def test_pruning_steps_no_plan_needs_keeps_the_optimal_cost(case):
    g, w, m = CASES[case]()
    start, goal, h = _heuristic(g, w, m)
    engine = Engine.for_grammar(g)
    useful = h.pruner(goal.mission)
    assert useful is not None
    pruned, _ = search(engine, start, goal, h, "optimal", None, None, useful=useful)
    full, _ = search(engine, start, goal, h, "optimal", None, None)
    assert pruned.solved and full.solved
    assert pruned.cost == full.cost
    if case.startswith("rooms"):
        assert pruned.generated < full.generated  # the rooms left behind are not searched again
    assert goal(replay(engine, start, pruned.steps))


def test_three_tables_cost_more_to_find_than_one():
    """Instance counts: the tables found in one room share a label, and without
    counts the estimate was the same for one table as for five."""
    values = [_heuristic(*tables_case(n))[2].lmcut(_heuristic(*tables_case(n))[0]) for n in (1, 2, 3)]
    assert values[0] < values[1] < values[2]


def test_a_rule_whose_negated_link_now_holds_between_constants_is_dead():
    """Once robot -walls-> room holds and no rule deletes it, lookFirstWall cannot
    fire there again, so the estimate cannot re-create fresh, unmodelled walls: once
    two walls of the last room are measured it is exact (it was 2 short)."""
    g, w, m = rooms_case(2)
    res = plan(g, w, m)
    start, _, h = _heuristic(g, w, m)
    engine = Engine.for_grammar(g)
    last_walls = max(i for i, s in enumerate(res.steps) if s.rule == "lookFirstWall")
    state, left = start, res.cost
    for i, step in enumerate(res.steps):
        if i >= last_walls + 4:
            assert h.lmcut(state) == left, step
        state = engine.apply_step(state, step)
        left -= engine.cost_of(step.rule)


@pytest.mark.parametrize("case", ["rooms-3", "tables-2", "every-room-2"])
def test_native_optimal_costs_what_fast_downward_finds(case):
    from agm.fastdownward import solve
    g, w, m = CASES[case]()
    native = plan(g, w, m)
    fd = solve(g, w, m, mode="optimal", time_limit=120)
    assert native.solved and fd.status is Status.SOLVED
    assert native.cost == fd.cost


@pytest.mark.parametrize("case", sorted(CASES))
def test_fast_mode_plans_reach_the_mission_near_the_optimal_cost(case):
    g, w, m = CASES[case]()
    fast, best = plan(g, w, m, mode="fast"), plan(g, w, m)
    assert fast.solved
    start = State.from_model(w)
    assert pose(g, m, start)(replay(Engine.for_grammar(g), start, fast.steps))
    assert best.cost <= fast.cost <= 1.2 * best.cost


@pytest.mark.parametrize("case", ["rooms-3", "every-room-2"])
def test_walls_are_measured_in_order_in_the_relaxation_too(case):
    """mutex.py: a wall one of a kind, once measured, is never unmeasured again, so
    the relaxation can no longer close a room on its first, already measured wall:
    on these missions the estimate at the start is the optimal cost itself."""
    g, w, m = CASES[case]()
    start, _, h = _heuristic(g, w, m)
    assert h.lmcut(start) == plan(g, w, m).cost


def _move_cases():
    """Small grammars that create, delete and retype (the random conformance
    generator's), the constructs, and two of the project's families."""
    import sys
    import tempfile
    from pathlib import Path

    from agm.problem import load_problem
    root = Path(__file__).resolve().parent.parent
    sys.path.insert(0, str(root / "tools"))
    from conformance_gen import generate
    tmp = Path(tempfile.mkdtemp(prefix="agm-move-facts-"))
    for i in range(0, 600, 4):
        d = tmp / f"c{i}"
        d.mkdir()
        for name, text in generate(0, i).items():
            (d / name).write_text(text)
        try:
            p = load_problem(d / "grammar.aggl", d / "world.xml", d / "mission.aggt")
        except ValueError:
            continue
        yield f"random-{i}", p.grammar, p.world, p.mission
    for d in sorted((root / "tests" / "conformance" / "constructs").glob("*/grammar.aggl")):
        try:
            p = load_problem(d, d.with_name("world.xml"), d.with_name("mission.aggt"))
        except ValueError:
            continue
        yield d.parent.name, p.grammar, p.world, p.mission
    yield ("tables-2", *tables_case(2))
    yield ("rooms-2", *rooms_case(2))


def test_a_childs_abstraction_from_its_move_is_the_one_from_the_child_itself():
    """``move_facts`` (the state a move would make, never built) agrees with
    ``_child_facts`` (the state built) on every move of the first states of
    each case, in every abstraction; so do the link changes a step records, and
    the state a move builds from its change is the one rule application builds."""
    compared = 0
    for name, g, w, m in _move_cases():
        engine = Engine.for_grammar(g)
        start = State.from_model(w)
        goal = pose(g, m, start)
        for distinct in ("all", "constants", "auto"):
            h = RelaxedHeuristic(g, goal.mission, start, distinct=distinct)
            frontier, seen = [start], 0
            while frontier and seen < 30:
                st = frontier.pop(0)
                seen += 1
                for mv in engine.moves(st):
                    facts = h.move_facts(mv)
                    _, nxt = mv.apply()
                    ref = Move(mv.cr, st, mv.match).apply()[1] if type(mv) is Move else nxt  # (unevaluated)
                    assert (nxt.types, nxt.links, nxt.next_id, nxt.origin, nxt.activated) == \
                        (ref.types, ref.links, ref.next_id, ref.origin, ref.activated), (name, mv.cr.name)
                    added, removed = nxt.link_changes(st)
                    assert (set(added), set(removed)) == (nxt.links - st.links, st.links - nxt.links)
                    if facts is not None:
                        assert facts == h._child_facts(st, nxt), (name, distinct, mv.cr.name)
                        assert facts == h.abstract(nxt), (name, distinct, mv.cr.name)
                        compared += 1
                    frontier.append(nxt)
    assert compared > 2000


def test_a_type_index_patched_from_the_parent_is_the_one_built_whole():
    """``State.by_type`` of a state a step made (patched from its parent's) lists
    the same symbols per type as one built from the state's types."""
    from collections import defaultdict
    checked = 0
    for name, g, w, _m in _move_cases():
        engine = Engine.for_grammar(g)
        frontier = [State.from_model(w)]
        for _ in range(20):
            if not frontier:
                break
            st = frontier.pop(0)
            assert st.by_type  # (built, so that children patch it)
            for mv in engine.moves(st):
                _, nxt = mv.apply()
                whole = defaultdict(set)
                for i, t in nxt.types.items():
                    whole[t].add(i)
                got = {t: set(v) for t, v in nxt.by_type.items() if v}
                assert got == dict(whole), name
                checked += 1
                frontier.append(nxt)
    assert checked > 1000


def test_a_rule_that_matched_nothing_in_the_parent_is_skipped_only_where_no_match_is_lost():
    """``Engine.moves`` given the parent skips a rule that matched nothing there unless
    the step changed something it needs; what it yields is what matching every rule
    from scratch yields (another engine: nothing known), and a state asked again
    yields the same."""
    def found(moves):
        return sorted((mv.cr.name, tuple(sorted(mv.match.items()))) if type(mv) is Move
                      else (mv.step.rule, tuple(sorted(mv.step.params.items()))) for mv in moves)

    from conftest import grammar

    from agm.model import WorldModel
    # ``go`` needs the lock gone, which only ``unlock`` (a link removed) makes possible.
    locks = grammar("""
unlock : active(1)
{
    { a:ta(0,0) b:tb(0,0) a->b(lk) } => { a:ta(0,0) b:tb(0,0) }
}
go : active(1)
{
    { a:ta(0,0) b:tb(0,0) a->b(lk)* } => { a:ta(0,0) b:tb(0,0) a->b(done) }
}
""", "(ta)\n(tb)")
    locked = WorldModel()
    locked.add_symbol(1, "ta")
    locked.add_symbol(2, "tb")
    locked.add_link(1, 2, "lk")
    compared = skipped = 0
    for name, g, w, _m in [*_move_cases(), ("locks", locks, locked, None)]:
        engine, fresh = Engine(g), Engine(g)
        frontier: list[tuple[State, State | None]] = [(State.from_model(w), None)]
        for _ in range(25):
            if not frontier:
                break
            st, parent = frontier.pop(0)
            skipped += len(engine._asleep(st, parent))
            got = found(engine.moves(st, parent=parent))
            assert got == found(fresh.moves(st)), name
            assert got == found(engine.moves(st)), name       # (asked again: as found the first time)
            compared += 1
            for mv in engine.moves(st, parent=parent):
                frontier.append((mv.apply()[1], st))
    assert compared > 2000 and skipped > 1000


def _reference_ff(h: RelaxedHeuristic, facts: frozenset[int]) -> float:
    """FF as first written: every fact on one heap of (cost, fact), each fact's
    first cheapest achiever kept, the relaxed plan read back from the goal."""
    cost = [math.inf] * h.n_facts
    best = [-1] * h.n_facts
    heap = [(0.0, f) for f in facts]
    for f in facts:
        cost[f] = 0.0
    heapq.heapify(heap)
    unsat, acc = list(h.n_pre), [0.0] * len(h.actions)
    for ai in h.free:
        _, add, c = h.actions[ai]
        for e in add:
            if c < cost[e]:
                cost[e], best[e] = c, ai
                heapq.heappush(heap, (c, e))
    done = set()
    while heap:
        c, f = heapq.heappop(heap)
        if f in done:
            continue
        done.add(f)
        if f == h.goal:
            break
        for ai in h.pre_of[f]:
            acc[ai] += c
            unsat[ai] -= 1
            if unsat[ai] == 0:
                _, add, c0 = h.actions[ai]
                for e in add:
                    if acc[ai] + c0 < cost[e]:
                        cost[e], best[e] = acc[ai] + c0, ai
                        heapq.heappush(heap, (cost[e], e))
    else:
        return math.inf
    chosen, todo, seen = set(), [h.goal], set(facts)
    while todo:
        f = todo.pop()
        if f not in seen:
            seen.add(f)
            if best[f] >= 0:
                chosen.add(best[f])
                todo.extend(h.actions[best[f]][0])
    return sum(h.actions[ai][2] for ai in chosen)


def test_ff_is_what_one_heap_of_every_fact_gives():
    """``_relaxed_plan`` settles the state's facts off the heap, in the order the heap
    would: its FF is the one-heap reference's on the first states of each case (random
    grammars, constructs, families) and on 60 states of rooms-3 and tables-3."""
    compared = 0
    cases = [*_move_cases(), ("rooms-3", *rooms_case(3)), ("tables-3", *tables_case(3))]
    for name, g, w, m in cases:
        engine = Engine.for_grammar(g)
        start = State.from_model(w)
        h = RelaxedHeuristic(g, pose(g, m, start).mission, start, distinct="auto")
        frontier = [start]
        for _ in range(60 if name in ("rooms-3", "tables-3") else 15):
            if not frontier:
                break
            st = frontier.pop(0)
            facts = h.abstract(st)
            assert h._relaxed_plan(facts) == _reference_ff(h, facts), name
            compared += 1
            frontier += [mv.apply()[1] for mv in engine.moves(st)]
    assert compared > 1500


def test_the_lean_hmax_is_the_general_solvers_hmax():
    """``_hmax_solve`` (no running max; the state's facts settled first, off the heap)
    gives what the general Dijkstra gives for hmax, on the abstractions of the first
    states of each case."""
    compared = 0
    for name, g, w, m in _move_cases():
        engine = Engine.for_grammar(g)
        start = State.from_model(w)
        h = RelaxedHeuristic(g, pose(g, m, start).mission, start, distinct="auto")
        frontier = [start]
        for _ in range(15):
            if not frontier:
                break
            st = frontier.pop(0)
            facts = h.abstract(st)
            assert h._hmax_solve(facts) == h._solve(facts, True), name
            compared += 1
            frontier += [mv.apply()[1] for mv in engine.moves(st)]
    assert compared > 1500
