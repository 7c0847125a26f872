"""Verification of proposals: reachable by the grammar, or why not."""

from pathlib import Path

import pytest
from conftest import grammar, rooms, rooms_case, tables_case

from agm.aggl import load_grammar, parse_mission
from agm.model import model_from_structure
from agm.planner import plan, replay
from agm.rewrite import Engine
from agm.state import State
from agm.verify import Verifier

ROOT = Path(__file__).resolve().parent.parent


def mug_state_after(g, w, m, n):
    """The model after the first ``n`` steps of the paper's plan."""
    res = plan(g, w, m)
    eng = Engine(g)
    st = State.from_model(w)
    for s in res.steps[:n]:
        st = eng.apply_step(st, s)
    return st, res.steps


def test_each_step_of_the_paper_plan_verifies_as_that_rule(mug):
    g, w, m = mug
    v = Verifier(g)
    res = plan(g, w, m)
    eng = Engine(g)
    st = State.from_model(w)
    for step in res.steps:
        nxt = eng.apply_step(st, step)
        out = v.verify(st.to_model(), nxt.to_model())
        assert out.valid, (step, out.reason)
        assert [s.rule for s in out.steps] == [step.rule]
        st = nxt


def test_several_steps_in_one_proposal(mug):
    g, w, m = mug
    start, _ = mug_state_after(g, w, m, 9)   # the room is modelled
    end, _ = mug_state_after(g, w, m, 14)    # the mug is found
    out = Verifier(g).verify(start.to_model(), end.to_model())
    assert out.valid
    assert [s.rule for s in out.steps] == ["detectObstacle", "approachObstacle", "modelTable",
                                           "detectObjectInTable", "modelMugInTable"]


def test_no_change_is_valid(mug):
    g, w, _ = mug
    out = Verifier(g).verify(w, w)
    assert out.valid and out.steps == []


def test_mug_on_something_that_is_not_a_table_is_rejected(mug):
    g, w, m = mug
    st, _ = mug_state_after(g, w, m, 11)  # obstacle 7 approached, not yet modelled
    prop = st.to_model()
    prop.add_symbol(8, "mug")
    prop.add_link(8, 7, "in")
    out = Verifier(g).verify(st.to_model(), prop)
    assert not out.valid
    assert "symbol 8 (mug) is new, but no rule creates a 'mug'" in out.reason or "8" in out.reason


def test_retype_no_rule_allows_is_explained(mug):
    g, w, m = mug
    st, _ = mug_state_after(g, w, m, 10)  # obstacle 7 detected
    prop = st.to_model()
    prop.symbols[7].type = "mug"
    out = Verifier(g).verify(st.to_model(), prop)
    assert not out.valid
    assert "symbol 7 changes type obstacle -> mug, but no rule retypes 'obstacle' into 'mug'" in out.reason


def test_out_of_order_proposal_is_rejected_with_the_differences(mug):
    g, w, m = mug
    st, _ = mug_state_after(g, w, m, 10)  # obstacle 7 detected but not approached
    prop = st.to_model()
    prop.symbols[7].type = "table"        # modelTable needs the robot close first
    out = Verifier(g).verify(st.to_model(), prop)
    assert not out.valid
    assert "symbol 7: obstacle->table" in out.reason


def test_unknown_link_kind_is_explained(mug):
    g, w, _ = mug
    prop = w.copy()
    prop.add_link(2, 1, "carries")
    out = Verifier(g).verify(w, prop)
    assert not out.valid and "link 2->1(carries) is new, but no rule creates a 'carries' link" in out.reason


def test_passive_rules_explain_proposals_but_do_not_plan():
    g = grammar("""
fall : passive(1)
{
	{ m:mug t:table m->t(in) }
	=>
	{ m:mug t:table }
}
""")
    w = model_from_structure({1: "mug", 2: "table"}, [(1, 2, "in")])
    prop = model_from_structure({1: "mug", 2: "table"}, [])
    out = Verifier(g).verify(w, prop)
    assert out.valid and [s.rule for s in out.steps] == ["fall"]


def test_created_symbols_take_the_proposed_ids():
    g = grammar("spawn : active(1)\n{\n{ r:room }\n=>\n{ r:room o:obstacle o->r(in) }\n}\n")
    w = model_from_structure({1: "room", 5: "room"}, [])
    prop = model_from_structure({1: "room", 5: "room", 40: "obstacle", 41: "obstacle"},
                                [(40, 5, "in"), (41, 1, "in")])
    out = Verifier(g).verify(w, prop)
    assert out.valid
    assert sorted((s.params["o"], s.params["r"]) for s in out.steps) == [(40, 5), (41, 1)]


def test_detour_through_an_intermediate_state():
    # a -> b -> c: the proposal's only change (a to c) needs two moves through b.
    g = grammar("""
move : active(1)
{
	{ r:robot a:place b:place r->a(in) a->b(way) }
	=>
	{ r:robot a:place b:place r->b(in) a->b(way) }
}
""")
    links = [(2, 3, "way"), (3, 4, "way")]
    w = model_from_structure({1: "robot", 2: "place", 3: "place", 4: "place"}, links + [(1, 2, "in")])
    prop = model_from_structure({1: "robot", 2: "place", 3: "place", 4: "place"}, links + [(1, 4, "in")])
    out = Verifier(g).verify(w, prop)
    assert out.valid and [s.params["b"] for s in out.steps] == [3, 4]
    backwards = model_from_structure({1: "robot", 2: "place", 3: "place", 4: "place"}, links + [(1, 2, "in")])
    out = Verifier(g).verify(prop, backwards)
    assert not out.valid


def test_verification_ignores_attributes(mug):
    g, w, _ = mug
    prop = w.copy()
    prop.symbols[1].attributes["x"] = "3.5"
    assert Verifier(g).verify(w, prop).valid


def test_a_link_no_rule_makes_is_named_even_when_its_end_could_have_been_retyped():
    """A chair can come from an obstacle, but no rule puts a mug in a chair (or in the
    obstacle it was): the reason names the link, not just 'no sequence found'."""
    g = grammar("""
        examineAsChair : active(1) { { o:obstacle(0,0) } => { o:chair(0,0) } }
        examineAsTable : active(1) { { o:obstacle(0,0) } => { o:table(0,0) } }
        findMugOnTable : active(1) { { t:table(0,0) } => { t:table(0,0) m:mug(0,0) m->t(in) } }
        """, "(obstacle) (chair) (table) (mug)")
    cur = model_from_structure({3: "chair", 4: "table", 6: "obstacle"}, [])
    v = Verifier(g)
    out = v.verify(cur, model_from_structure({3: "chair", 4: "table", 5: "mug", 6: "obstacle"}, [(5, 3, "in")]))
    assert not out.valid and "no rule creates a 'in' link from 'mug' to 'chair'" in out.reason, out.reason
    assert v.verify(cur, model_from_structure({3: "chair", 4: "table", 5: "mug", 6: "obstacle"},
                                              [(5, 4, "in")])).valid
    # An obstacle becoming a table and getting its mug in one proposal is fine.
    assert v.verify(cur, model_from_structure({3: "chair", 4: "table", 5: "mug", 6: "table"}, [(5, 6, "in")])).valid


def test_an_update_made_by_an_eq_effect_verifies():
    # (eq self x) compares symbols: settling 1 clears every other object's reach.
    g = grammar("""
settle : active(1)
{
	{ self:obj }
	=>
	{ self:obj self->self(done) }
	effect
	{
		(forall x:obj (when (not (eq self x)) (not (reach x x))))
	}
}
""")
    cur = model_from_structure({1: "obj", 2: "obj", 3: "obj"}, [(1, 1, "reach"), (2, 2, "reach"), (3, 3, "reach")])
    prop = model_from_structure({1: "obj", 2: "obj", 3: "obj"}, [(1, 1, "reach"), (1, 1, "done")])
    out = Verifier(g).verify(cur, prop)
    assert out.valid and [(s.rule, s.params) for s in out.steps] == [("settle", {"self": 1})], out.reason
    wrong = model_from_structure({1: "obj", 2: "obj", 3: "obj"}, [(1, 1, "done"), (2, 2, "reach")])
    assert not Verifier(g).verify(cur, wrong).valid


@pytest.mark.parametrize("k", [2, 3])
def test_a_whole_multi_room_plan_as_one_proposal_is_accepted(k):
    """The robot leaves floor 2 through a door after that floor became a room: a link whose
    end is retyped on the way.  The check used to look at the current types only and
    rejected the plan ("no rule deletes a 'in' link from 'robot' to 'floor'")."""
    g = load_grammar(ROOT / "grammars" / "mug-rooms.aggl")
    w, mission = rooms(k)
    res = plan(g, w, parse_mission(mission), mode="fast")
    assert res.solved
    st = State.from_model(w)
    eng = Engine(g)
    for s in res.steps:
        st = eng.apply_step(st, s)
    r = Verifier(g).verify(w, st.to_model(), time_limit=60)
    assert r.valid, r.reason
    replayed = State.from_model(w)
    for s in r.steps:
        replayed = eng.apply_step(replayed, s)
    assert replayed.key() == st.key()        # the steps found explain the proposal exactly


@pytest.mark.parametrize("case", [("rooms", 5), ("tables", 3), ("every-room", 3)])
def test_a_whole_optimal_plan_of_each_family_as_one_proposal_is_accepted(case):
    """Rooms walked through (the robot's 'in' link comes and goes), several tables made in
    one room, a table in every room: the verifier finds steps that make the proposal."""
    family, n = case
    g, w, m = rooms_case(n) if family == "rooms" else (
        tables_case(n) if family == "tables" else rooms_case(n, every=True))
    res = plan(g, w, m)
    assert res.solved
    eng = Engine(g)
    st = replay(eng, State.from_model(w), res.steps)
    r = Verifier(g).verify(w, st.to_model(), time_limit=60)
    assert r.valid, r.reason
    assert _same_up_to_created_ids(replay(eng, State.from_model(w), r.steps), st, max(w.symbols) + 1)


def _same_up_to_created_ids(a: State, b: State, base: int) -> bool:
    """Isomorphic, with every symbol older than ``base`` mapped to itself."""
    import networkx as nx

    def graph(st: State) -> nx.MultiDiGraph:
        g = nx.MultiDiGraph()
        for i, t in st.types.items():
            g.add_node(i, k=(t, i if i < base else None))
        for s, d, l in st.links:
            g.add_edge(s, d, l=l)
        return g
    return bool(nx.is_isomorphic(graph(a), graph(b), node_match=lambda x, y: x["k"] == y["k"],
                                 edge_match=lambda x, y: sorted(e["l"] for e in x.values())
                                 == sorted(e["l"] for e in y.values())))


def test_a_verification_cut_by_its_time_limit_says_so_and_is_not_invalid():
    g = load_grammar(ROOT / "grammars" / "mug-rooms.aggl")
    w, mission = rooms(3)
    res = plan(g, w, parse_mission(mission), mode="fast")
    st = State.from_model(w)
    eng = Engine(g)
    for s in res.steps:
        st = eng.apply_step(st, s)
    r = Verifier(g).verify(w, st.to_model(), time_limit=1e-4)
    assert not r.valid and r.timed_out and "time limit" in r.reason


def test_a_valid_result_hands_over_the_proposal_as_the_next_current_model(mug):
    """A valid result's ``state`` passed back as the current model (as the executive's
    head does) gives the verdicts the model itself gives, and is the proposal's structure."""
    g, w, m = mug
    eng = Engine(g)
    held, fresh = Verifier(g), Verifier(g)
    st, known = State.from_model(w), None
    for step in plan(g, w, m).steps:
        nxt = eng.apply_step(st, step)
        a = held.verify(st.to_model() if known is None else known, nxt.to_model())
        b = fresh.verify(st.to_model(), nxt.to_model())
        assert a.valid and b.valid, (step, a.reason, b.reason)
        assert [s.rule for s in a.steps] == [s.rule for s in b.steps] == [step.rule]
        want = State.from_model(nxt.to_model())
        assert a.state is not None
        assert (a.state.types, a.state.links, a.state.next_id) == (want.types, want.links, want.next_id)
        # Geometry (a pose hung on an RT link) is left out as converting the model does.
        posed = nxt.to_model()
        posed.add_symbol(999, "pose")
        posed.add_link(1, 999, "RT")
        assert Verifier(g).verify(a.state, posed).reason == "no structural change"
        known, st = a.state, nxt
    # On the handed-over state, a change no rule makes is still rejected, and holds no state.
    bad = st.to_model()
    bad.symbols[1].type = "table"
    out = held.verify(known, bad)
    assert not out.valid and out.state is None and "symbol 1 changes type" in out.reason
