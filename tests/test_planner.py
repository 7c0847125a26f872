"""The native planner: the paper's plan, modes, outcomes, creation, hierarchy."""

import threading

import pytest
from conftest import grammar

from agm import parse_grammar, parse_mission
from agm.heuristic import RelaxedHeuristic
from agm.mission import MissionError, pose
from agm.model import model_from_structure
from agm.planner import plan, replay
from agm.plans import Status
from agm.rewrite import Engine
from agm.state import State

PAPER_PLAN = ["modelYaw", "lookFirstWall", "modelWall", "lookNextWall", "modelWall", "lookNextWall", "modelWall",
              "lookNextWall", "modelLastWall", "detectObstacle", "approachObstacle", "modelTable",
              "detectObjectInTable", "modelMugInTable"]


def test_paper_mug_plan(mug):
    g, w, m = mug
    res = plan(g, w, m)
    assert res.status is Status.SOLVED
    assert [s.rule for s in res.steps] == PAPER_PLAN
    assert res.cost == 15  # approachObstacle costs 2
    # Ids the created symbols will get are in the plan: walls 3..6, obstacle 7, object 8.
    assert res.steps[1].params == {"r": 1, "f": 2, "w1": 3, "w2": 4, "w3": 5, "w4": 6}
    assert res.steps[9].params["o"] == 7 and res.steps[12].params["o"] == 8
    final = replay(Engine(g), State.from_model(w), res.steps)
    assert final.types[2] == "room" and final.types[7] == "table" and final.types[8] == "mug"
    assert sorted(t for i, t in final.types.items() if t == "wall") == ["wall"] * 4


def test_fast_mode_finds_the_paper_plan_too(mug):
    g, w, m = mug
    res = plan(g, w, m, mode="fast")
    assert res.solved and len(res.steps) == 14


def test_optimal_prefers_cheaper_plan_over_shorter():
    g = grammar("""
direct : active(10)
{
	{ a:place b:place r:robot r->a(in) }
	=>
	{ a:place b:place r:robot r->b(in) }
}
step : active(1)
{
	{ a:place b:place r:robot r->a(in) a->b(way) }
	=>
	{ a:place b:place r:robot r->b(in) a->b(way) }
}
""")
    w = model_from_structure({1: "robot", 2: "place", 3: "place", 4: "place"},
                             [(1, 2, "in"), (2, 3, "way"), (3, 4, "way")])
    m = parse_mission("{ 1:robot 4:place 1->4(in) }")
    res = plan(g, w, m)
    assert [s.rule for s in res.steps] == ["step", "step"] and res.cost == 2


def test_only_active_rules_plan():
    g = grammar("appear : passive(1)\n{\n{ r:room }\n=>\n{ r:room m:mug m->r(in) }\n}\n")
    w = model_from_structure({1: "room"}, [])
    res = plan(g, w, parse_mission("{ 1:room m:mug m->1(in) }"))
    assert res.status is Status.UNSOLVABLE


def test_unsolvable_when_search_space_exhausted():
    g = grammar("toggle : active(1)\n{\n{ r:robot r->r(off) }\n=>\n{ r:robot r->r(on) }\n}\n"
                "untoggle : active(1)\n{\n{ r:robot r->r(on) }\n=>\n{ r:robot r->r(off) }\n}\n")
    w = model_from_structure({1: "robot"}, [(1, 1, "off")])
    res = plan(g, w, parse_mission("{ 1:robot 1->1(on) 1->1(off) }"))  # on and off at once: never
    assert res.status is Status.UNSOLVABLE and "exhausted" in res.message


def test_missing_constant_is_a_clear_error(mug):
    g, w, _ = mug
    with pytest.raises(MissionError, match="mission constant 42 is not a symbol of the world"):
        plan(g, w, parse_mission("{ 42:robot }", "m.aggt"))


COUNTER = """
more : active(1)
{
	{ r:room }
	=>
	{ r:room o:obstacle o->r(in) }
}
"""


def test_creation_within_the_bound_and_repeated_states_are_merged():
    g = grammar(COUNTER)
    w = model_from_structure({1: "room"}, [])
    pattern = " ".join(f"o{i}:obstacle o{i}->1(in)" for i in range(12))
    res = plan(g, w, parse_mission("{ 1:room " + pattern + " }"))
    assert res.solved and len(res.steps) == 12
    # Merged up to renaming: one state per number of obstacles.
    assert res.expanded <= 13


def test_relaxed_analysis_proves_unsolvable_at_once():
    g = grammar(COUNTER)
    w = model_from_structure({1: "room"}, [])
    res = plan(g, w, parse_mission("{ 1:room x:mug }"), time_limit=5)
    assert res.status is Status.UNSOLVABLE and res.expanded == 0


def test_time_limit_and_cancellation():
    # Obstacles can be created without end, and the mission wants one outside
    # the room: relaxed-reachable (negation is ignored), never true.
    g = grammar(COUNTER)
    w = model_from_structure({1: "room"}, [])
    m = parse_mission("{ 1:room a:obstacle b:obstacle a->1(in) b->1(in)* }")
    res = plan(g, w, m, time_limit=0.3, max_new_symbols=10**9)
    assert res.status is Status.TIMEOUT and "time limit" in res.message
    cancel = threading.Event()
    threading.Timer(0.2, cancel.set).start()
    res = plan(g, w, m, cancel=cancel, max_new_symbols=10**9)
    assert res.status is Status.CANCELLED


def test_bound_reached_is_not_unsolvable():
    # The same endless creation, under the default bound on world growth: the
    # answer says which bound was hit, and comes once the bounded space is spent.
    g = grammar(COUNTER)
    w = model_from_structure({1: "room"}, [])
    m = parse_mission("{ 1:room a:obstacle b:obstacle a->1(in) b->1(in)* }")
    res = plan(g, w, m, max_new_symbols=5)
    assert res.status is Status.BOUND and "at most 5 symbols" in res.message
    assert res.expanded == 6  # 0..5 obstacles
    # Within reach of the bound, the plan is found as before.
    pattern = " ".join(f"o{i}:obstacle o{i}->1(in)" for i in range(5))
    assert plan(g, w, parse_mission("{ 1:room " + pattern + " }"), max_new_symbols=5).solved


HIER = """
hierarchical goThere : active(1)
{
	{ r:robot a:place b:place r->a(in) }
	=>
	{ r:robot a:place b:place r->b(in) }
}
step : active(3)
{
	{ r:robot a:place b:place r->a(in) a->b(way) }
	=>
	{ r:robot a:place b:place r->b(in) a->b(way) }
}
"""


def test_hierarchical_steps_decompose_into_executable_rules():
    g = grammar(HIER)
    w = model_from_structure({1: "robot", 2: "place", 3: "place", 4: "place"},
                             [(1, 2, "in"), (2, 3, "way"), (3, 4, "way")])
    m = parse_mission("{ 1:robot 4:place 1->4(in) }")
    abstract = plan(g, w, m, decompose=False)
    assert [s.rule for s in abstract.steps] == ["goThere"] and abstract.steps[0].hierarchical
    res = plan(g, w, m)
    assert [s.rule for s in res.steps] == ["step", "step"]
    assert all(s.parent == "goThere" for s in res.steps)
    assert res.cost == 6
    final = replay(Engine(g), State.from_model(w), res.steps)
    assert (1, 4, "in") in final.links


DORMANT = """
unlock : active(1) activates(open)
{
	{ d:door }
	=>
	{ d:door d->d(unlocked) }
}
dormant open : active(1)
{
	{ d:door d->d(unlocked) }
	=>
	{ d:door d->d(open) }
}
"""


def test_dormant_rule_needs_activation_when_the_grammar_enforces_it():
    g = parse_grammar("name=t\ndormant = enforced\n===\n" + DORMANT)
    w = model_from_structure({1: "door"}, [(1, 1, "unlocked")])
    res = plan(g, w, parse_mission("{ 1:door 1->1(open) }"))
    assert [s.rule for s in res.steps] == ["unlock", "open"]


def test_dormant_rule_plans_like_any_by_default_as_in_the_original():
    # The original's planner records activations but its check is switched off.
    w = model_from_structure({1: "door"}, [(1, 1, "unlocked")])
    res = plan(grammar(DORMANT), w, parse_mission("{ 1:door 1->1(open) }"))
    assert [s.rule for s in res.steps] == ["open"]


def test_mission_with_negated_link_and_precondition():
    g = grammar(COUNTER + "\nmark : active(1)\n{\n{ o:obstacle }\n=>\n{ o:obstacle o->o(seen) }\n}\n")
    w = model_from_structure({1: "room"}, [])
    m = parse_mission("{ 1:room a:obstacle b:obstacle a->1(in) b->1(in) a->a(seen) b->b(seen)* }")
    res = plan(g, w, m)
    assert res.solved and sorted(s.rule for s in res.steps) == ["mark", "more", "more"]


def test_engine_is_reused_per_grammar_and_rebuilt_when_it_changes(mug):
    g, _, _ = mug
    e1 = Engine.for_grammar(g)
    assert Engine.for_grammar(g) is e1
    rule = next(iter(g.rules.values()))
    old = rule.cost
    try:
        rule.cost = old + 1  # a changed cost must not be served from the cache
        assert Engine.for_grammar(g) is not e1
    finally:
        rule.cost = old


def test_repeated_plans_agree(mug):
    g, w, m = mug
    a, b = plan(g, w, m), plan(g, w, m)
    assert [s.to_dict() for s in a.steps] == [s.to_dict() for s in b.steps] and a.cost == b.cost == 15


def test_heuristic_abstractions_are_relaxations(mug):
    g, w, m = mug
    st = State.from_model(w)
    for distinct in ("constants", "all", "auto"):
        h = RelaxedHeuristic(g, m, st, distinct=distinct)
        assert h.hmax(st) <= 15 and h(st)[0] == h.hmax(st) and h(st)[1] == h.hadd(st)
        # The abstraction computed from a parent equals the one computed from scratch.
        for _, nxt, _ in Engine(g).successors(st):
            assert h._child_facts(st, nxt) == h.abstract(nxt)


def test_compiled_matcher_agrees_with_generic_one():
    from agm.matching import Matcher
    g = grammar("""
r : active(1)
{
	{ a:place b:place c:place a->b(way) b->c(way) a->c(way)* }
	=>
	{ a:place b:place c:place a->c(way) }
}
""")
    w = model_from_structure({i: "place" for i in range(1, 6)},
                             [(1, 2, "way"), (2, 3, "way"), (3, 4, "way"), (2, 4, "way"), (1, 3, "way"), (4, 5, "way")])
    st = State.from_model(w)
    mt = Matcher(g.rules["r"].lhs, g.types)
    fast = list(mt.matches(st))
    slow = list(mt._matches_rec(st, {}, mt._plan(frozenset()), None))
    assert fast == slow and {(b["a"], b["b"], b["c"]) for b in fast} == {(1, 2, 4), (1, 3, 4), (2, 4, 5), (3, 4, 5)}
    assert list(mt.matches(st, {"a": 2})) == [b for b in slow if b["a"] == 2]


def test_lmcut_is_admissible_and_at_least_hmax(mug):
    """Along the optimal plan, hmax <= LM-cut <= the true remaining cost."""
    from agm.heuristic import RelaxedHeuristic

    g, w, m = mug
    res = plan(g, w, m)
    eng = Engine(g)
    st = State.from_model(w)
    h = RelaxedHeuristic(g, m, st)
    remaining = res.cost
    for step in [None, *res.steps]:
        if step is not None:
            st = eng.apply_step(st, step)
            remaining -= g.rules[step.rule].plan_cost
        assert h.hmax(st) <= h.lmcut(st) <= remaining
    # Two independent goals: hmax takes the larger, LM-cut adds them up.
    g2 = grammar("flip : active(1)\n{\n{ r:robot r->r(off) }\n=>\n{ r:robot r->r(on) }\n}\n")
    w2 = model_from_structure({1: "robot", 2: "robot"}, [(1, 1, "off"), (2, 2, "off")])
    s2 = State.from_model(w2)
    h2 = RelaxedHeuristic(g2, parse_mission("{ 1:robot 2:robot 1->1(on) 2->2(on) }"), s2)
    assert (h2.hmax(s2), h2.lmcut(s2)) == (1, 2)


def test_lmcut_and_hmax_searches_find_equal_costs():
    import agm.planner as P

    g = grammar(HIER.replace("hierarchical goThere", "goThere").replace("active(1)", "active(5)"))
    w = model_from_structure({1: "robot", 2: "place", 3: "place", 4: "place", 5: "place"},
                             [(1, 2, "in"), (2, 3, "way"), (3, 4, "way"), (4, 5, "way"), (2, 5, "way")])
    m = parse_mission("{ 1:robot 5:place 1->5(in) }")
    costs = []
    for heuristic in ("hmax", "lmcut"):
        old, P.OPTIMAL_HEURISTIC = P.OPTIMAL_HEURISTIC, heuristic
        try:
            costs.append(plan(g, w, m).cost)
        finally:
            P.OPTIMAL_HEURISTIC = old
    assert costs == [3, 3]


def test_an_unsolvable_mission_with_hierarchical_rules_is_proven_once_the_space_runs_out():
    # No time budget for a "hierarchical phase": the search with every rule
    # exhausts the space, and that is the proof for the concrete rules too.
    g = grammar(HIER)
    w = model_from_structure({1: "robot", 2: "place", 3: "place", 4: "place"}, [(1, 2, "in"), (2, 3, "way")])
    res = plan(g, w, parse_mission("{ 1:robot 4:place 1->4(in) 4->4(way) }"))
    assert res.status is Status.UNSOLVABLE and res.expanded <= 10


def test_only_a_first_hierarchical_step_is_decomposed():
    # goThere twice: the first becomes concrete steps, the second stays abstract
    # until the plan reaches it (the executive replans after every change).
    g = grammar(HIER + """
pick : active(1)
{
	{ r:robot a:place b:box r->a(in) b->a(at) }
	=>
	{ r:robot a:place b:box r->a(in) r->b(holds) }
}
""")
    w = model_from_structure({1: "robot", 2: "place", 3: "place", 4: "place", 5: "box"},
                             [(1, 2, "in"), (2, 3, "way"), (3, 4, "way"), (4, 2, "way"), (5, 4, "at")])
    res = plan(g, w, parse_mission("{ 1:robot 2:place 5:box 1->2(in) 1->5(holds) }"))
    assert res.solved
    rules = [(s.rule, s.hierarchical) for s in res.steps]
    assert rules == [("step", False), ("step", False), ("pick", False), ("goThere", True)], rules
    assert res.cost == 3 + 3 + 1 + 1


def test_a_hierarchical_combo_first_in_the_plan_is_replanned_not_a_crash():
    """A combo marked hierarchical cannot be decomposed like a rule (it has no RHS of its
    own): the planner forbids it and replans; it used to raise AttributeError."""
    g = grammar("""
move : active(1)
{
	{ r:robot a:place b:place r->a(in) a->b(way) }
	=>
	{ r:robot a:place b:place r->b(in) a->b(way) }
}
hierarchical twice : active(1)
{
	move as m1
	move as m2
	where:
	m1.b = m2.a
}
""")
    w = model_from_structure({1: "robot", 2: "place", 3: "place", 4: "place"},
                             [(1, 2, "in"), (2, 3, "way"), (3, 4, "way")])
    res = plan(g, w, parse_mission("{ 1:robot 4:place 1->4(in) }"))
    assert res.solved and [s.rule for s in res.steps] == ["move", "move"]


def test_planning_and_verifying_leave_no_cycles_for_the_garbage_collector():
    """The recursive matchers and groundings break their own reference cycles: what
    a search made is freed as it goes, not held until the garbage collector runs."""
    import gc

    from conftest import rooms_case, tables_case

    from agm.verify import Verifier
    cases = [rooms_case(2), tables_case(2)]
    gc.collect()
    gc.set_debug(gc.DEBUG_SAVEALL)
    try:
        for g, w, m in cases:
            for mode in ("optimal", "fast"):
                res = plan(g, w, m, mode=mode)
                assert res.solved
            st = Engine(g).apply_step(State.from_model(w), res.steps[0])
            assert Verifier(g).verify(w, st.to_model()).valid
            # A relaxed task built and dropped (as a verification's complete search does),
            # its instance counts included: they do not hold the heuristic that holds them.
            start = State.from_model(w)
            h = RelaxedHeuristic(g, pose(g, m, start).mission, start, distinct="auto")
            assert h.counts is not None or g is cases[0][0]
            h.hmax(start)
            del h
        gc.collect()
        left = [type(o).__name__ for o in gc.garbage]
    finally:
        gc.set_debug(0)
        gc.garbage.clear()
    assert left == []


def test_the_collector_is_paused_while_planning_and_restored_after():
    """plan() runs with the cyclic garbage collector off (a search makes no cycles, above)
    and leaves it as it found it: on, or off where the caller had turned it off; also when
    planning raises, and with several threads planning at once.  So does verify()."""
    import gc

    from conftest import rooms_case

    from agm.collector import paused
    g, w, m = rooms_case(1)
    assert gc.isenabled()
    assert plan(g, w, m).solved and gc.isenabled()
    gc.disable()
    try:
        assert plan(g, w, m).solved and not gc.isenabled()
    finally:
        gc.enable()
    with pytest.raises(ValueError, match="unknown planning mode"):
        plan(g, w, m, mode="sideways")
    assert gc.isenabled()
    from agm.verify import Verifier
    st = Engine(g).apply_step(State.from_model(w), plan(g, w, m).steps[0])
    assert Verifier(g).verify(w, st.to_model()).valid and gc.isenabled()
    # Nested and overlapping pauses: on again only when the last one ends.
    inside = threading.Event()
    release = threading.Event()

    def other() -> None:
        with paused():
            inside.set()
            release.wait(5)
    t = threading.Thread(target=other)
    with paused():
        assert not gc.isenabled()
        t.start()
        assert inside.wait(5)
    assert not gc.isenabled()      # (the other thread is still in)
    release.set()
    t.join(5)
    assert gc.isenabled()
