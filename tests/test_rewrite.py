"""Rewriting semantics (the paper's section 4.1), one rule at a time."""

from conftest import grammar

from agm import parse_grammar
from agm.model import model_from_structure
from agm.rewrite import Engine
from agm.state import State


def apply_all(g, types, links, rule):
    st = State.from_model(model_from_structure(types, links))
    eng = Engine(g)
    out = []
    cr = eng.compiled[rule]
    for m in cr.matches(st):
        nxt, b = cr.apply(st, m)
        out.append((b, nxt))
    return out


def test_matching_is_injective():
    g = grammar("pair : active(1)\n{\n{ a:place b:place }\n=>\n{ a:place b:place a->b(seen) }\n}\n")
    res = apply_all(g, {1: "place"}, [], "pair")
    assert res == []  # one place cannot play both a and b
    res = apply_all(g, {1: "place", 2: "place"}, [], "pair")
    assert sorted((b["a"], b["b"]) for b, _ in res) == [(1, 2), (2, 1)]


def test_created_symbols_get_fresh_ids_and_deleted_lose_their_links():
    g = grammar("""
swap : active(1)
{
	{ r:robot o:old r->o(has) }
	=>
	{ r:robot n:new r->n(has) }
}
""")
    [(b, st)] = apply_all(g, {1: "robot", 5: "old", 7: "other"}, [(1, 5, "has"), (5, 7, "next"), (7, 5, "back")],
                          "swap")
    assert b["n"] == 8  # past the largest id of the world
    assert st.types == {1: "robot", 7: "other", 8: "new"}
    assert st.links == frozenset({(1, 8, "has")})  # dangling links of the deleted symbol are gone


def test_retyping_keeps_id_and_links():
    g = grammar("""
recognise : active(1)
{
	{ r:robot o:obstacle r->o(close) }
	=>
	{ r:robot o:table r->o(close) }
}
""")
    [(b, st)] = apply_all(g, {1: "robot", 2: "obstacle", 3: "room"}, [(1, 2, "close"), (2, 3, "in")], "recognise")
    assert st.types[2] == "table"
    assert st.links == frozenset({(1, 2, "close"), (2, 3, "in")})


def test_subtype_matches_parent_type_node_and_keeps_its_type():
    g = grammar("""
load : active(1)
{
	{ v:vhcl o:obj o->o(free) }
	=>
	{ v:vhcl o:obj o->v(at) }
}
""", types="(vhcl)\n(trck arpl : vhcl)\n(obj)")
    res = apply_all(g, {1: "trck", 2: "arpl", 3: "obj"}, [(3, 3, "free")], "load")
    assert sorted(b["v"] for b, _ in res) == [1, 2]
    for b, st in res:
        assert st.types[b["v"]] in ("trck", "arpl")  # not retyped to the pattern's vhcl


def test_negated_lhs_link_must_be_absent():
    g = grammar("approach : active(1)\n{\n{ r:robot o:obstacle r->o(close)* }\n=>\n"
                "{ r:robot o:obstacle r->o(close) }\n}\n")
    assert len(apply_all(g, {1: "robot", 2: "obstacle"}, [], "approach")) == 1
    assert apply_all(g, {1: "robot", 2: "obstacle"}, [(1, 2, "close")], "approach") == []


CLEAN = "clean : active(1)\n{\n{ t:table }\n=>\n{ t:table t->t(dirty)* t->t(clean) }\n}\n"


def test_negated_rhs_only_link_is_created_as_the_original_planner_does():
    [(_, st)] = apply_all(grammar(CLEAN), {1: "table"}, [], "clean")
    assert st.links == frozenset({(1, 1, "clean"), (1, 1, "dirty")})


def test_negated_rhs_only_link_is_deleted_if_present_when_the_grammar_opts_in():
    g = parse_grammar("name=t\nrhs_negated = absent\n===\n" + CLEAN)
    [(_, st)] = apply_all(g, {1: "table"}, [(1, 1, "dirty")], "clean")
    assert st.links == frozenset({(1, 1, "clean")})
    [(_, st)] = apply_all(g, {1: "table"}, [], "clean")  # and applies when absent too
    assert st.links == frozenset({(1, 1, "clean")})


TOGGLE = """
toggle : active(1)
{
	{ a:node b:node }
	=>
	{ a:node b:node }
	effect
	{
		(and (on a b) (not (on a b)) (not (off a b)) (off a b))
	}
}
"""


def test_effect_literals_apply_in_the_order_written():
    [(b, st), _] = apply_all(grammar(TOGGLE), {1: "node", 2: "node"}, [], "toggle")
    assert st.links == frozenset({(b["a"], b["b"], "off")})  # the later literal wins


def test_effect_deletions_first_when_the_grammar_opts_in():
    g = parse_grammar("name=t\neffect_order = deletes_first\n===\n" + TOGGLE)
    [(b, st), _] = apply_all(g, {1: "node", 2: "node"}, [], "toggle")
    assert st.links == frozenset({(b["a"], b["b"], "on"), (b["a"], b["b"], "off")})


SPAWN = """
spawn : active(1)
{
	{ r:room }
	=>
	{ r:room n:thing r->n(has) }
	effect
	{
		(forall x:thing (seen x x))
	}
}
"""


def test_effect_forall_ranges_over_the_symbols_the_rule_creates():
    [(b, st)] = apply_all(grammar(SPAWN), {1: "room", 2: "thing"}, [], "spawn")
    assert (2, 2, "seen") in st.links and (b["n"], b["n"], "seen") in st.links


def test_effect_forall_over_the_symbols_before_when_the_grammar_opts_in():
    g = parse_grammar("name=t\neffect_domain = before\n===\n" + SPAWN)
    [(b, st)] = apply_all(g, {1: "room", 2: "thing"}, [], "spawn")
    assert (2, 2, "seen") in st.links and (b["n"], b["n"], "seen") not in st.links


def test_effect_retype():
    g = grammar("""
paint : active(1)
{
	{ a:thing }
	=>
	{ a:thing }
	effect
	{
		(forall x:thing (when (and (not (= x a)) (near a x)) (retype x painted)))
	}
}
""", types="(thing)\n(painted : thing)")
    res = {b["a"]: st for b, st in apply_all(g, {1: "thing", 2: "thing", 3: "thing"}, [(1, 2, "near")], "paint")}
    assert res[1].types == {1: "thing", 2: "painted", 3: "thing"}
    assert res[2].types == {1: "thing", 2: "thing", 3: "thing"}


def test_self_links_and_parallel_links_with_different_labels():
    g = grammar("flip : active(1)\n{\n{ r:robot r->r(off) }\n=>\n{ r:robot r->r(on) }\n}\n")
    [(_, st)] = apply_all(g, {1: "robot", 2: "x"}, [(1, 1, "off"), (1, 2, "a"), (1, 2, "b")], "flip")
    assert st.links == frozenset({(1, 1, "on"), (1, 2, "a"), (1, 2, "b")})


def test_effect_forall_when_reads_the_state_before_the_rule():
    g = grammar("""
move : active(1)
{
	{ r:robot a:place b:place r->a(in) }
	=>
	{ r:robot a:place b:place r->b(in) }
	effect
	{
		(forall thing:object
			(when (in thing r)
				(and (not (at thing a)) (at thing b))))
	}
}
""")
    types = {1: "robot", 2: "place", 3: "place", 4: "object", 5: "object"}
    links = [(1, 2, "in"), (4, 1, "in"), (4, 2, "at"), (5, 2, "at")]
    res = {b["b"]: st for b, st in apply_all(g, types, links, "move")}
    st = res[3]
    assert (4, 3, "at") in st.links and (4, 2, "at") not in st.links  # carried along
    assert (5, 2, "at") in st.links and (5, 3, "at") not in st.links  # not held: stays


def test_precondition_filters_matches():
    g = grammar("""
go : active(1)
{
	{ r:robot a:place b:place r->a(in) }
	=>
	{ r:robot a:place b:place r->b(in) }
	precondition
	{
		(not (blocked a b))
	}
}
""")
    res = apply_all(g, {1: "robot", 2: "place", 3: "place", 4: "place"}, [(1, 2, "in"), (2, 3, "blocked")], "go")
    assert sorted(b["b"] for b, _ in res) == [4]


def test_state_key_ignores_names_of_created_symbols():
    g = grammar("spawn : active(1)\n{\n{ r:room }\n=>\n{ r:room o:obstacle o->r(in) }\n}\n")
    eng = Engine(g)
    st = State.from_model(model_from_structure({1: "room"}, []))
    cr = eng.compiled["spawn"]
    a, _ = cr.apply(st, {"r": 1})
    ab, _ = cr.apply(a, {"r": 1})
    # The same two obstacles with their ids swapped are the same state.
    swapped = State({1: "room", 2: "obstacle", 3: "obstacle"}, frozenset({(3, 1, "in"), (2, 1, "in")}), 4, 2)
    assert ab.key() == swapped.key()
    assert a.key() != ab.key()


def _rooms_with_wall_chains(order: list[int]) -> State:
    """Rooms 1-3 (original), each with four created walls in a chain (first, next,
    next, next), the rooms' walls numbered in ``order``: symbols told apart only
    by refining colours along the chain."""
    types: dict[int, str] = {1: "room", 2: "room", 3: "room", 4: "robot"}
    links = {(4, 1, "in")}
    ids = iter(range(10, 10 + 4 * len(order)))
    for room in order:
        walls = [next(ids) for _ in range(4)]
        for w in walls:
            types[w] = "wall"
            links.add((w, room, "of"))
        links.add((room, walls[0], "first"))
        links |= {(a, b, "next") for a, b in zip(walls, walls[1:])}
    return State(types, frozenset(links), 10 + 4 * len(order), 10)


def test_state_key_is_canonical_where_only_refinement_tells_created_symbols_apart():
    import random
    rng = random.Random(7)
    reference = _rooms_with_wall_chains([1, 2, 3]).key()
    for _ in range(50):
        order = [1, 2, 3]
        rng.shuffle(order)
        st = _rooms_with_wall_chains(order)
        # Created ids permuted at random as well (not only room by room).
        perm = list(range(10, 22))
        rng.shuffle(perm)
        ren = dict(zip(range(10, 22), perm))
        moved = State({ren.get(i, i): t for i, t in st.types.items()},
                      frozenset((ren.get(a, a), ren.get(b, b), lb) for a, b, lb in st.links), 22, 10)
        assert st.key() == moved.key() == reference
    # Not the same state: room 2's chain forks (its first wall is followed by two).
    st = _rooms_with_wall_chains([1, 2, 3])
    links = (set(st.links) - {(15, 16, "next")}) | {(14, 16, "next")}
    assert State(dict(st.types), frozenset(links), 22, 10).key() != reference
    # Nor is one with a wall moved to another room.
    links = (set(st.links) - {(10, 1, "of")}) | {(10, 2, "of")}
    assert State(dict(st.types), frozenset(links), 22, 10).key() != reference


def test_state_numbers_follow_keys_and_invariants_follow_the_steps():
    """``StateIds`` gives two states one number exactly when their keys are equal;
    the invariant a state derives from its parent is the one computed afresh."""
    from conftest import rooms_case, tables_case

    from agm.state import StateIds
    compared = 0
    for g, w, _ in (rooms_case(3), tables_case(3), rooms_case(2, every=True)):
        engine = Engine(g)
        start = State.from_model(w)
        start.invariant()
        frontier, states = [start], []
        while frontier and len(states) < 250:
            st = frontier.pop(0)
            states.append(st)
            frontier += [mv.apply()[1] for mv in engine.moves(st)]
        ids, number_of = StateIds(), {}
        for st in states:
            fresh = State(st.types, st.links, st.next_id, st.base, st.activated)
            assert st.invariant() == fresh.invariant()
            n = ids(st)
            assert number_of.setdefault(st.key(), n) == n
            compared += 1
        assert len(set(number_of.values())) == len(number_of) < len(states)   # (duplicates were found)
    # Renamed created symbols: one number; a different chain: another.
    ids = StateIds()
    a = ids(_rooms_with_wall_chains([1, 2, 3]))
    assert ids(_rooms_with_wall_chains([3, 1, 2])) == a
    st = _rooms_with_wall_chains([1, 2, 3])
    forked = State(dict(st.types), frozenset((set(st.links) - {(15, 16, "next")}) | {(14, 16, "next")}), 22, 10)
    assert forked.invariant() == st.invariant() and ids(forked) != a   # (told apart by their keys)
    assert compared == 750


def test_combo_applies_parts_in_sequence_with_where_bindings():
    g = grammar("""
move : active(1)
{
	{ r:robot a:place b:place r->a(in) a->b(way) }
	=>
	{ r:robot a:place b:place r->b(in) a->b(way) }
}
twice : active(1)
{
	move as m1
	move as m2
	where:
	m1.b = m2.a
}
""")
    eng = Engine(g)
    st = State.from_model(model_from_structure({1: "robot", 2: "place", 3: "place", 4: "place"},
                                               [(1, 2, "in"), (2, 3, "way"), (3, 4, "way")]))
    apps = list(eng.combo_applications(eng.combos["twice"], st))
    assert len(apps) == 1
    params, nxt = apps[0]
    assert params["m1.a"] == 2 and params["m2.b"] == 4
    assert (1, 4, "in") in nxt.links


def test_combo_step_replays_exactly_the_parts_it_names():
    g = grammar("""
move : active(1)
{
	{ r:robot a:place b:place r->a(in) a->b(way) }
	=>
	{ r:robot a:place b:place r->b(in) a->b(way) }
}
upto2 : active(1) activates(move)
{
	move as s1
	move as s2 optional
	where:
	s1.b = s2.a
}
""")
    eng = Engine(g)
    st = State.from_model(model_from_structure({1: "robot", 2: "place", 3: "place", 4: "place"},
                                               [(1, 2, "in"), (2, 3, "way"), (3, 4, "way")]))
    from agm.plans import Step
    one = eng.apply_step(st, Step("upto2", {"s1.r": 1, "s1.a": 2, "s1.b": 3}))
    assert (1, 3, "in") in one.links  # the optional second move was skipped
    assert "move" in one.activated    # the combo's own activates applies
    two = eng.apply_step(st, Step("upto2", {"s1.r": 1, "s1.a": 2, "s1.b": 3, "s2.r": 1, "s2.a": 3, "s2.b": 4}))
    assert (1, 4, "in") in two.links


def test_apply_to_model_keeps_attributes_and_geometry(mug):
    from agm.model import WorldModel
    from agm.plans import Step
    from agm.rewrite import apply_to_model

    g, w, _ = mug
    model = w.copy()
    model.symbols[1].attributes["pose"] = "0 0 0"
    model.add_symbol(50, "transform")
    model.add_link(1, 50, "RT", {"tx": "1.5"})
    after = apply_to_model(Engine(g), model, Step("modelYaw", {"r": 1, "f": 2}))
    assert isinstance(after, WorldModel)
    assert (1, 2, "yaw") in after.links
    assert after.symbols[1].attributes == {"pose": "0 0 0", "name": "robot"}
    assert after.links[(1, 50, "RT")].attributes == {"tx": "1.5"}


def test_eq_compares_symbols_as_the_original_does():
    # The construct of the deployed grammar that once read as a link labelled
    # 'eq' and made missions falsely unsolvable.
    g = grammar("""
settle : active(1)
{
	{ self:obj }
	=>
	{ self:obj }
	effect
	{
		(forall x:obj (when (not (eq self x)) (not (reach x x))))
	}
}
""")
    types = {1: "obj", 2: "obj"}
    res = {b["self"]: st for b, st in apply_all(g, types, [(1, 1, "reach"), (2, 2, "reach")], "settle")}
    assert res[1].links == frozenset({(1, 1, "reach")})
    assert res[2].links == frozenset({(2, 2, "reach")})
