"""AGGL parsing: both grammar forms, includes, types, rule options, formulas,
missions, and errors that say where and what."""

import pytest
from conftest import grammar

from agm import GrammarError, parse_grammar, parse_mission
from agm import formula as F
from agm.aggl import load_grammar, mission_from_xml

MOVE = """
move : active(3)
{
	{
		r:robot(0,0)
		a:place(-100,0)
		b:place(100,0)
		r->a(in)  # comment after a link
		a->b(way)
	}
	=>
	{
		r:robot(0,0)
		a:place
		b:place
		r->b(in)
		a->b(way)
	}
}
"""


def test_untyped_form_with_header_comments_and_optional_coordinates():
    g = parse_grammar("name=nav\nfontSize=14\n===\n# a comment line\n" + MOVE)
    assert g.name == "nav" and g.properties["fontSize"] == "14"
    assert not g.types.declared
    r = g.rules["move"]
    assert r.active and r.cost == 3
    assert set(r.lhs.nodes) == {"r", "a", "b"}
    assert r.lhs.nodes["a"].pos == (-100.0, 0.0) and r.rhs.nodes["a"].pos is None
    assert r.links_deleted == [("r", "a", "in")] and r.links_created == [("r", "b", "in")]


def test_typed_form_with_several_parents():
    g = grammar(MOVE, types="(robot)\n(place)\n(room corridor : place)\n(hall : room corridor)")
    th = g.types
    assert th.declared
    assert th.ancestors("hall") == {"hall", "room", "corridor", "place"}
    assert th.descendants("place") == {"place", "room", "corridor", "hall"}
    assert th.is_a("hall", "corridor") and not th.is_a("place", "room")


def test_typed_grammar_refuses_undeclared_type():
    with pytest.raises(GrammarError, match=r"node 'r' has undeclared type 'robot'"):
        grammar(MOVE, types="(place)")


def test_undeclared_parent_is_an_error():
    with pytest.raises(GrammarError, match="parent type 'thing' is not declared"):
        grammar(MOVE, types="(robot)\n(place : thing)")


def test_rule_options_passive_hierarchical_dormant_success_activates():
    g = grammar("""
hierarchical big : passive(4) success(0.5) activates(small)
{
	{ r:robot }
	=>
	{ r:robot r->r(done) }
}
dormant small : active(1)
{
	{ r:robot r->r(done) }
	=>
	{ r:robot }
}
""")
    big, small = g.rules["big"], g.rules["small"]
    assert not big.active and big.hierarchical and big.success == 0.5 and big.activates == ("small",)
    assert big.plan_cost == 8  # expected cost: 4 / 0.5
    assert small.dormant and small.active


def test_precondition_and_effect_formulas():
    g = grammar("""
go : active(1)
{
	{ r:robot a:place b:place r->a(in) }
	=>
	{ r:robot a:place b:place r->b(in) }
	precondition
	{
		(and (not (blocked a b)) (or (= a a) (exists x:place (way a x))))
	}
	effect
	{
		(forall thing:object
			(when (in thing r)
				(and (not (in thing a)) (in thing b))))
	}
}
""")
    r = g.rules["go"]
    pre = r.precondition
    assert isinstance(pre, F.And) and isinstance(pre.args[0], F.Not)
    assert pre.args[0].arg == F.LinkAtom("blocked", "a", "b")
    assert isinstance(pre.args[1].args[1], F.Exists)
    eff = r.effect
    assert isinstance(eff, F.Forall) and eff.vars == (("thing", "object"),)
    assert isinstance(eff.body, F.When)


TIDY = """
tidy : active(1)
{
	{ r:robot t:table r->t(near)* r->t(holds) }
	=>
	{ r:robot t:table r->t(near) t->t(dirty)* r->t(holds)* }
}
"""


def test_negated_links_on_the_rhs_are_created_as_in_the_original():
    r = grammar(TIDY).rules["tidy"]
    assert [l.key for l in r.lhs.negative] == [("r", "t", "near")]
    # The original's planner ignores an RHS star: the link is created (and a
    # positive LHS link starred on the RHS is removed, then created again).
    assert r.links_created == [("r", "t", "near"), ("t", "t", "dirty"), ("r", "t", "holds")]
    assert r.links_deleted == [("r", "t", "holds")]


def test_negated_links_on_the_rhs_absent_afterwards_when_the_grammar_opts_in():
    r = parse_grammar("name=t\nrhs_negated = absent\n===\n" + TIDY).rules["tidy"]
    assert r.links_created == [("r", "t", "near")]
    assert r.links_deleted == [("r", "t", "holds"), ("t", "t", "dirty")]


def test_a_bad_semantics_choice_is_named():
    with pytest.raises(GrammarError, match="effect_order = later.*sequence, deletes_first"):
        parse_grammar("name=t\neffect_order = later\n===\n" + TIDY)


def test_combo_rule():
    g = grammar(MOVE + """
twice : active(5)
{
	move as first
	move as second optional
	where:
	first.b = second.a
	first.r = second.r
}
""")
    c = g.rules["twice"]
    assert [p.alias for p in c.parts] == ["first", "second"] and c.parts[1].optional
    assert c.where == [[("first", "b"), ("second", "a")], [("first", "r"), ("second", "r")]]


def test_combo_with_unknown_variable_is_refused():
    with pytest.raises(GrammarError, match="rule 'move' has no variable 'zz'"):
        grammar(MOVE + "\nc : active(1)\n{\n move as m\n where:\n m.zz = m.r\n}\n")


def test_include_relative_then_search_path(tmp_path):
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "base.aggl").write_text("name=base\n===\n" + MOVE)
    main = tmp_path / "main.aggl"
    main.write_text("name=main\n===\ninclude(lib/base.aggl)\n")
    assert "move" in load_grammar(main).rules
    # An absolute path from another machine is found by name along the search path.
    other = tmp_path / "other.aggl"
    other.write_text("name=o\n===\ninclude(/home/someone/robot/etc/base.aggl)\n")
    want = r"other.aggl:3:1: included file '/home/someone/robot/etc/base.aggl' not found"
    with pytest.raises(GrammarError, match=want):
        load_grammar(other)
    assert "move" in load_grammar(other, [str(tmp_path / "lib")]).rules


def test_syntax_error_names_file_line_column_and_expectation(tmp_path):
    bad = tmp_path / "bad.aggl"
    bad.write_text("name=x\n===\nmove : active(1)\n{\n\t{\n\t\tr:robot\n\t\tr->(in)\n\t}\n=>\n{ }\n}\n")
    with pytest.raises(GrammarError) as e:
        load_grammar(bad)
    msg = str(e.value)
    assert msg.startswith(f"{bad}:7:6: syntax error: found '('")
    assert "expected a node id" in msg
    assert e.value.location.line == 7 and e.value.location.column == 6


def test_undeclared_node_in_link():
    with pytest.raises(GrammarError, match=r":6:\d+: link r->x\(in\) uses undeclared node 'x'"):
        parse_grammar("===\nm : active(1)\n{\n\t{\n\t\tr:robot\n\t\tr->x(in)\n\t}\n\t=>\n\t{ }\n}\n")


def test_unknown_effect_variable():
    with pytest.raises(GrammarError, match="effect uses unknown variable 'q'"):
        grammar("m : active(1)\n{\n{ r:robot }\n=>\n{ r:robot }\neffect\n{\n(in r q)\n}\n}\n")


def test_stray_parenthesis_in_effect_is_tolerated_with_a_warning():
    g = grammar("m : active(1)\n{\n{ r:robot }\n=>\n{ r:robot }\neffect\n{\n(when (a r r) (not (a r r)))\n)\n}\n}\n")
    assert g.rules["m"].effect is not None
    assert any("ignored unbalanced ')'" in w for w in g.warnings)


def test_duplicate_rules():
    dup = MOVE + MOVE
    g = parse_grammar("===\n" + dup)
    assert any("repeats its definition" in w for w in g.warnings)
    with pytest.raises(GrammarError, match="defined twice, differently"):
        parse_grammar("===\n" + MOVE + MOVE.replace("active(3)", "active(4)"))


def test_mission_constants_variables_and_precondition():
    m = parse_mission("{\n\t1:robot(0,0)\n\tx:place\n\t1->x(in)\n\ty:place\n\tx->y(way)*\n}\n"
                      "precondition\n{\n\t(not (= x y))\n}\n")
    assert m.constants == {"1": 1}
    assert m.variables == ["x", "y"]
    assert m.pattern.negative[0].key == ("x", "y", "way")
    assert isinstance(m.precondition, F.Not)


def test_mission_syntax_error():
    with pytest.raises(GrammarError, match=r"m.aggt:3:\d+: syntax error"):
        parse_mission("{\n 1:robot\n 1->(in)\n}\n", "m.aggt")


def test_xml_target_numeric_ids_are_constants():
    m = mission_from_xml('<AGMModel>\n<symbol id="1" type="robot"/>\n<symbol id="obj1" type="object"/>\n'
                         '<link src="1" dst="obj1" label="know"/>\n</AGMModel>')
    assert m.constants == {"1": 1} and m.variables == ["obj1"]
    with pytest.raises(GrammarError, match=r":2: target link 1->zz\(know\) uses undeclared symbol 'zz'"):
        mission_from_xml('<AGMModel><symbol id="1" type="robot"/>\n<link src="1" dst="zz" label="know"/>'
                         '</AGMModel>', "t.xml")


def test_old_agm_form_without_kind_or_separator(tmp_path):
    f = tmp_path / "old.agm"
    f.write_text("name=final\nvertexDiameter=40\n\nstartRule\n{\n\t{\n\t\ts:start(1,2)\n\t}\n\t=>\n\t{\n"
                 "\t\tr:robot(1,2)\n\t}\n}\n")
    g = load_grammar(f)
    assert g.rules["startRule"].active and g.rules["startRule"].created == ["r"]


def test_eq_and_equals_are_the_same_comparison_and_create_is_refused():
    g = grammar("r : active(1)\n{\n{ a:t b:t }\n=>\n{ a:t b:t }\n"
                "precondition { (and (not (eq a b)) (not (= a b))) }\n}\n")
    assert g.rules["r"].precondition == F.And((F.Not(F.Eq("a", "b")), F.Not(F.Eq("a", "b"))))
    with pytest.raises(GrammarError, match=r"<string>:\d+.*'\(create \.\.\.\)' in a formula is not supported"):
        grammar("r : active(1)\n{\n{ a:t }\n=>\n{ a:t }\neffect { (create n t) }\n}\n")


def test_an_include_that_redefines_a_rule_differently_names_both_places(tmp_path):
    (tmp_path / "base.aggl").write_text("name=base\n===\n" + MOVE)
    top = tmp_path / "top.aggl"
    top.write_text("name=top\n===\n" + MOVE.replace("active(3)", "active(4)") + "\ninclude(base.aggl)\n")
    with pytest.raises(GrammarError) as e:
        load_grammar(top)
    msg = str(e.value)
    assert "defined twice, differently" in msg and f"{tmp_path / 'base.aggl'}:" in msg and f"{top}:" in msg
    top.write_text("name=top\n===\n" + MOVE + "\ninclude(base.aggl)\n")
    g = load_grammar(top)  # the same rule word for word: a warning
    assert any("repeats its definition" in w and "included at" in w for w in g.warnings)


def test_what_is_no_effect_is_a_load_error_and_extra_formulas_warn():
    with pytest.raises(GrammarError, match=r"effect \(exists x:t \(l a x\)\) cannot be an effect"):
        grammar("r : active(1)\n{\n{ a:t }\n=>\n{ a:t }\neffect { (exists x:t (l a x)) }\n}\n")
    with pytest.raises(GrammarError, match=r"effect \(not \(and"):
        grammar("r : active(1)\n{\n{ a:t }\n=>\n{ a:t }\neffect { (not (and (l a a) (m a a))) }\n}\n")
    g = grammar("r : active(1)\n{\n{ a:t }\n=>\n{ a:t }\neffect { (l a a) (m a a) }\n}\n")
    assert g.rules["r"].effect == F.And((F.LinkAtom("l", "a", "a"), F.LinkAtom("m", "a", "a")))
    assert any("reads only the first" in w for w in g.warnings)


def test_comment_lines_before_the_header():
    g = parse_grammar("# a comment\nname=commented\n# another\n===\n" + MOVE)
    assert g.name == "commented" and "move" in g.rules
