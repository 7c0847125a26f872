"""PDDL export and Fast Downward backend: real Fast Downward runs, no mocks.

The main check is differential: on each problem the native optimal planner and
Fast Downward's optimal search (on the compiled task) must find plans of the
same cost, and every Fast Downward plan is replayed by the native engine
inside ``solve`` (a plan that does not reach the mission raises).  The small
grammars below each make a wrong encoding of one feature give a different
optimal cost (or an unreplayable plan).
"""

from __future__ import annotations

import json
import math
import os
import re
import time
from dataclasses import replace
from pathlib import Path

import pytest
from conftest import CORPUS, ROOT

import agm
from agm.aggl import GrammarError, parse_grammar, parse_mission
from agm.fastdownward import find_fast_downward, solve
from agm.grammar import Mission, Pattern, PatternLink, PatternNode, is_int
from agm.heuristic import RelaxedHeuristic
from agm.mission import MissionError
from agm.model import ModelError
from agm.pddl import UnsupportedFeature, compile_pddl, estimate_pool
from agm.pddl.relaxed import relaxed_analysis
from agm.pddl.select import select
from agm.planner import plan
from agm.plans import Status
from agm.problem import load_problem
from agm.worldio import world_from_xml

try:
    find_fast_downward()
except Exception as e:  # noqa: BLE001  # pragma: no cover - only without up-fast-downward
    pytest.skip(f"Fast Downward not available: {e}", allow_module_level=True)


def world(symbols: str, links: str = "") -> agm.WorldModel:
    syms = "".join(f'<symbol id="{i}" type="{t}"/>' for i, t in
                   (s.split(":") for s in symbols.split()))
    lks = "".join(f'<link src="{a}" dst="{b}" label="{l}"/>' for a, b, l in
                  (re.fullmatch(r"(\d+)->(\d+)\((\w+)\)", x).groups() for x in links.split()))
    return world_from_xml(f"<AGMModel>{syms}{lks}</AGMModel>")


def same_cost(g, w, m, expect: float | None = None, **kw):
    native = plan(g, w, m, mode="optimal")
    fd = solve(g, w, m, mode="optimal", **kw)
    assert native.solved, native.message
    assert fd.solved, fd.message
    assert fd.cost == pytest.approx(native.cost), (native.steps, fd.steps)
    if expect is not None:
        assert native.cost == pytest.approx(expect)
    return native, fd


def corpus(*parts: str) -> Path:
    p = CORPUS.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"corpus file {p} missing")
    return p


# -- the shared problems ------------------------------------------------------------

@pytest.fixture(scope="module")
def mug():
    g = agm.load_grammar(ROOT / "grammars" / "mug.aggl")
    w = agm.load_world(ROOT / "grammars" / "mug-world.xml")
    m = agm.load_mission(ROOT / "grammars" / "mug-mission.aggt")
    return g, w, m


def test_mug_optimal_cost_and_ids(mug):
    native, fd = same_cost(*mug, expect=15)
    assert len(native.steps) == len(fd.steps) == 14
    assert fd.pool == 6 and fd.attempts[0]["pool"] == 6 and len(fd.attempts) == 1
    # Created symbols get the ids the native planner gives: 3..6, 7, 8.
    created = {s.rule: s.params for s in fd.steps if s.rule in ("lookFirstWall", "detectObstacle",
                                                                "detectObjectInTable")}
    assert [created["lookFirstWall"][v] for v in ("w1", "w2", "w3", "w4")] == [3, 4, 5, 6]
    assert created["detectObstacle"]["o"] == 7
    assert created["detectObjectInTable"]["o"] == 8
    assert fd.seconds > 0


def test_mug_fast_mode(mug):
    fd = solve(*mug, mode="fast")
    assert fd.solved and "lama-first" in fd.search
    assert fd.cost >= 15


def test_mug_pool_is_six(mug):
    task = compile_pddl(*mug)
    assert task.pool == 6
    assert task.instances == {"lookFirstWall": 1, "detectObstacle": 1, "detectObjectInTable": 1}
    assert sum(estimate_pool(*mug).values()) == 3


def test_no_dummy_parameters(mug):
    g = mug[0]
    task = compile_pddl(*mug)
    actions = dict(re.findall(r"\(:action (\S+)\n\s+:parameters \(([^)]*)\)", task.domain))
    for r in g.plain_rules:
        name = next(n for n, i in task.actions.items() if i.kind == "rule" and i.rule == r.name)
        params = actions[name].split()
        assert len(params) == len(r.lhs.nodes) + len(r.created), (r.name, params)
        if not r.created:
            assert "pool" not in task.domain.split(f"(:action {name}\n")[1].split("(:action")[0]


def test_goal_is_an_action_not_exists(mug):
    task = compile_pddl(*mug)
    assert "(:goal (mission-achieved))" in task.problem
    assert "exists" not in task.problem and "exists" not in task.domain
    block = task.domain.split("(:action achieve-mission")[1]
    params = re.search(r":parameters \(([^)]*)\)", block).group(1).split()
    assert params == ["?t", "?m"]
    assert "(is-robot s1)" in block and "(link-in ?m ?t)" in block
    assert "increase" not in block  # cost 0


def test_requirements_only_as_needed():
    g = agm.load_grammar(corpus("examples", "basic", "grammar.aggl"))
    w = agm.load_world(corpus("examples", "basic", "initialModel.xml"))
    m = agm.load_mission(corpus("examples", "basic", "targetModel.aggt"))
    task = compile_pddl(g, w, m)
    req = re.search(r"\(:requirements ([^)]*)\)", task.domain).group(1).split()
    assert ":action-costs" in req and ":equality" in req
    assert ":conditional-effects" not in req and ":negative-preconditions" not in req
    assert task.pool == 0 and "pool" not in task.domain
    same_cost(g, w, m, expect=230)


def test_missing_mission_constant_raises(mug):
    g, w, _ = mug
    m = parse_mission("{ 99:robot }")
    with pytest.raises(MissionError):
        compile_pddl(g, w, m)
    with pytest.raises(MissionError):
        solve(g, w, m)


def test_logistics_typed():
    d = corpus("examples", "logisticsTyped")
    g, w, m = agm.load_grammar(d / "domain.aggl"), agm.load_world(d / "init.xml"), agm.load_mission(d / "goal.xml")
    same_cost(g, w, m, expect=10)


def test_logistics_untyped():
    d = corpus("examples", "logistics")
    g, w, m = agm.load_grammar(d / "domain.aggl"), agm.load_world(d / "init.xml"), agm.load_mission(d / "goal.xml")
    same_cost(g, w, m, expect=10)


def test_hri_clean_table_easy():
    d = corpus("AGGLPlanner", "example_HRI", "clean_table_easy")
    g, w = agm.load_grammar(d / "HRI.aggl"), agm.load_world(d / "init.xml")
    native, fd = same_cost(g, w, agm.load_mission(d / "target1.xml"), expect=3)
    assert {s.rule for s in fd.steps} == {"findObjectVisually", "recognizeObjTable", "tellHumanAboutTable"}


def test_corpus_combo_rules():
    d = corpus("examples", "egg")
    g = agm.load_grammar(d / "grammar_combo.aggl", search_path=[str(corpus("examples", "workingCopy", "egg"))])
    w, m = agm.load_world(d / "init.xml"), agm.load_mission(d / "goal.xml")
    native, fd = same_cost(g, w, m, expect=3)
    assert any(s.rule.endswith("Combo") for s in fd.steps)


# -- hand-written grammars, one feature each -----------------------------------------

CREATE = """
types
{
	(robot)
	(cup)
}
===
makeCup : active(1)
{
	{
		r:robot
	}
	=>
	{
		r:robot
		c:cup
		r->c(owns)
	}
}
"""

THREE_CUPS = "{ 1:robot a:cup b:cup c:cup 1->a(owns) 1->b(owns) 1->c(owns) }"


def test_creation_pool_and_ids():
    g, w, m = parse_grammar(CREATE), world("1:robot"), parse_mission(THREE_CUPS)
    native, fd = same_cost(g, w, m, expect=3)
    assert fd.task.instances == {"makeCup": 3} and fd.pool == 3
    assert sorted(s.params["c"] for s in fd.steps) == [2, 3, 4]
    assert [s.params["c"] for s in fd.steps] == [2, 3, 4]  # ids in creation order


def test_pool_doubling_on_unsolvable():
    g, w, m = parse_grammar(CREATE), world("1:robot"), parse_mission(THREE_CUPS)
    fd = solve(g, w, m, pool=1)
    assert fd.solved and fd.cost == 3
    assert [(a["pool"], a["status"]) for a in fd.attempts] == [(1, "unsolvable"), (2, "unsolvable"),
                                                               (4, "solved")]
    assert fd.pool == 4


def test_unsolvable_without_retry():
    g, w = parse_grammar(CREATE), world("1:robot")
    m = parse_mission("{ 1:robot a:cup a->1(owns) }")  # nothing makes a cup own something
    fd = solve(g, w, m)
    assert fd.status is Status.UNSOLVABLE and len(fd.attempts) == 1
    assert not plan(g, w, m).solved


DELETE = """
types
{
	(robot)
	(box)
}
===
dispose : active(1)
{
	{
		r:robot
		b:box
		r->b(holds)
	}
	=>
	{
		r:robot
	}
}
grab : active(3)
{
	{
		r:robot
		b:box
		r->b(holds)*
	}
	=>
	{
		r:robot
		b:box
		r->b(holds)
	}
}
"""


def test_deletion():
    g = parse_grammar(DELETE)
    w = world("1:robot 2:box 3:box 4:box", "1->2(holds) 1->3(holds)")
    m = parse_mission("{ 1:robot } precondition { (forall b:box (not (holds 1 b))) }")
    native, fd = same_cost(g, w, m, expect=2)
    assert sorted(s.params["b"] for s in fd.steps) == [2, 3]
    dispose = compile_pddl(g, w, m).domain.split("(:action dispose")[1].split("(:action")[0]
    assert "(not (is-box ?b))" in dispose
    assert re.search(r"\(forall \(\?del-other\)\s+\(and\s+\(not \(link-holds \?b \?del-other\)\)\s+"
                     r"\(not \(link-holds \?del-other \?b\)\)\)\)", dispose), dispose


RETYPE = """
types
{
	(vehicle)
	(truck plane : vehicle)
	(jet : plane)
	(city)
	(hangar : city)
}
===
drive : active(1)
{
	{
		t:truck
		a:city
		b:city
		t->a(at)
	}
	=>
	{
		t:truck
		a:city
		b:city
		t->b(at)
	}
}
fly : active(3)
{
	{
		p:plane
		a:city
		b:city
		p->a(at)
	}
	=>
	{
		p:plane
		a:city
		b:city
		p->b(at)
	}
}
convert : active(1)
{
	{
		v:vehicle
		h:hangar
		v->h(at)
	}
	=>
	{
		v:jet
		h:hangar
		v->h(at)
	}
}
"""


def test_retyping_with_hierarchy():
    # convert's vehicle node matches the truck, which becomes a jet (a plane):
    # it must then fly (3); driving (1) would need the stale truck type.
    g = parse_grammar(RETYPE)
    w = world("1:truck 2:hangar 3:city", "1->2(at)")
    m = parse_mission("{ 1:plane 3:city 1->3(at) }")
    native, fd = same_cost(g, w, m, expect=4)
    assert [s.rule for s in fd.steps] == ["convert", "fly"]
    convert = compile_pddl(g, w, m).domain.split("(:action convert")[1].split("(:action")[0]
    # No pattern reads "jet": it gets no predicate; "plane" is added, "vehicle" was already true.
    assert "(not (is-truck ?v))" in convert and "(is-plane ?v)" in convert
    assert "is-jet" not in convert and "(is-vehicle ?v))" not in convert.split(":effect")[1]


NEGATED = """
types
{
	(robot)
	(item)
}
===
reset : active(1)
{
	{
		r:robot
		x:item
	}
	=>
	{
		r:robot
		x:item
		r->x(mark)*
	}
}
unmark : active(5)
{
	{
		r:robot
		x:item
		r->x(mark)
	}
	=>
	{
		r:robot
		x:item
	}
}
tag : active(1)
{
	{
		r:robot
		x:item
		r->x(tag)*
		r->x(mark)*
	}
	=>
	{
		r:robot
		x:item
		r->x(tag)
	}
}
"""


def test_negated_links():
    # tag needs mark absent (negated LHS link).  Read as the original's planner
    # does, reset's RHS-only negated link creates mark: only unmark (5) helps.
    w = world("1:robot 2:item", "1->2(mark)")
    native, fd = same_cost(parse_grammar(NEGATED), w, parse_mission("{ 1:robot 2:item 1->2(tag) }"), expect=6)
    assert [s.rule for s in fd.steps] == ["unmark", "tag"]
    # Opted in to "absent afterwards", reset deletes mark for 1.
    g = parse_grammar("name=negated\nrhs_negated = absent\n===\n" + NEGATED)
    native, fd = same_cost(g, w, parse_mission("{ 1:robot 2:item 1->2(tag) }"), expect=2)
    assert [s.rule for s in fd.steps] == ["reset", "tag"]
    # A negated mission link is a negative precondition of the goal.
    same_cost(g, w, parse_mission("{ 1:robot x:item 1->x(mark)* }"), expect=1)


EFFECT = """
types
{
	(robot)
	(room)
	(item)
}
===
pick : active(1)
{
	{
		r:robot
		x:item
		a:room
		r->a(in)
		x->a(in)
		r->x(carries)*
	}
	=>
	{
		r:robot
		x:item
		a:room
		r->a(in)
		x->a(in)
		r->x(carries)
	}
}
move : active(1)
{
	{
		r:robot
		a:room
		b:room
		r->a(in)
		a->b(door)
	}
	=>
	{
		r:robot
		a:room
		b:room
		r->b(in)
		a->b(door)
	}
	effect
	{
		(forall x:item
			(when (carries r x)
				(and (not (in x a)) (in x b))))
	}
}
push : active(5)
{
	{
		x:item
		a:room
		b:room
		x->a(in)
		a->b(door)
	}
	=>
	{
		x:item
		a:room
		b:room
		x->b(in)
		a->b(door)
	}
}
"""


def test_effect_forall_when():
    g = parse_grammar(EFFECT)
    w = world("1:robot 2:room 3:room 4:item 5:item", "1->2(in) 2->3(door) 4->2(in) 5->2(in)")
    m = parse_mission("{ 1:robot 3:room 4:item 5:item 1->3(in) 4->3(in) 5->3(in) }")
    native, fd = same_cost(g, w, m, expect=3)
    assert sorted(s.rule for s in fd.steps) == ["move", "pick", "pick"]
    assert "hmax" in fd.search  # real conditional effects: LM-cut cannot be used


CLASH = """
types
{
	(node)
}
===
flip : active(1)
{
	{
		a:node
		b:node
		a->b(on)*
	}
	=>
	{
		a:node
		b:node
		a->b(on)
	}
	effect
	{
		(forall x:node (when (off x b) (not (on x b))))
	}
}
clearOff : active(3)
{
	{
		a:node
		b:node
		a->b(off)
	}
	=>
	{
		a:node
		b:node
	}
}
"""


def test_effect_deletion_after_rhs_creation():
    # The engine applies effect deletions after the RHS's additions: while
    # 1->2(off) holds, flip's new link is deleted again.
    g = parse_grammar(CLASH)
    w = world("1:node 2:node", "1->2(off)")
    native, fd = same_cost(g, w, parse_mission("{ 1:node 2:node 1->2(on) }"), expect=4)
    assert [s.rule for s in fd.steps] == ["clearOff", "flip"]


DORMANT = """
types
{
	(robot)
	(room)
}
===
walk : active(3)
{
	{
		r:robot
		a:room
		b:room
		r->a(in)
	}
	=>
	{
		r:robot
		a:room
		b:room
		r->b(in)
	}
}
unlock : active(1) activates(run)
{
	{
		r:robot
		r->r(room)*
	}
	=>
	{
		r:robot
		r->r(room)
	}
}
run : active(1) dormant
{
	{
		r:robot
		a:room
		b:room
		r->a(in)
	}
	=>
	{
		r:robot
		a:room
		b:room
		r->b(in)
	}
}
never : active(0) dormant
{
	{
		r:robot
	}
	=>
	{
		r:robot
		r->r(done)
	}
}
"""


def test_dormant_and_activates():
    g = parse_grammar("dormant = enforced\n===\n" + DORMANT)
    w = world("1:robot 2:room 3:room 4:room", "1->2(in)")
    native, fd = same_cost(g, w, parse_mission("{ 1:robot 2:room 4:room 1->4(in) 1->2(in)* }"), expect=2)
    assert [s.rule for s in fd.steps] == ["unlock", "run"]
    task = compile_pddl(g, w, parse_mission("{ 1:robot 4:room 1->4(in) }"))
    assert "(activated-run)" in task.domain and "never" not in task.domain  # never activated: left out
    assert "(is-room ?x)" in task.domain and "(link-room ?src ?dst)" in task.domain  # label = type name


COMBO = """
types
{
	(robot)
	(room)
}
===
step : passive(1)
{
	{
		r:robot
		a:room
		b:room
		r->a(in)
		a->b(door)
	}
	=>
	{
		r:robot
		a:room
		b:room
		r->b(in)
		a->b(door)
	}
}
single : active(3)
{
	{
		r:robot
		a:room
		b:room
		r->a(in)
		a->b(door)
	}
	=>
	{
		r:robot
		a:room
		b:room
		r->b(in)
		a->b(door)
	}
}
twoSteps : active(1)
{
	step as s1
	step as s2 optional
	where:
	s1.b = s2.a
	s1.r = s2.r
}
"""


def test_combo_rules():
    g = parse_grammar(COMBO)
    w = world("1:robot 2:room 3:room 4:room", "1->2(in) 2->3(door) 3->4(door)")
    native, fd = same_cost(g, w, parse_mission("{ 1:robot 4:room 1->4(in) }"), expect=1)
    assert [s.rule for s in fd.steps] == ["twoSteps"]
    assert fd.steps[0].params == {"s1.r": 1, "s1.a": 2, "s1.b": 3, "s2.r": 1, "s2.a": 3, "s2.b": 4}
    # The optional part skipped: one combo step, robot in room 3.
    native, fd = same_cost(g, w, parse_mission("{ 1:robot 3:room 1->3(in) }"), expect=1)
    assert fd.steps[0].params == {"s1.r": 1, "s1.a": 2, "s1.b": 3}


COSTS = """
types
{
	(robot)
	(place)
}
===
slow : active(1) success(0.4)
{
	{
		r:robot
		a:place
		b:place
		r->a(at)
	}
	=>
	{
		r:robot
		a:place
		b:place
		r->b(at)
	}
}
hop : active(1) success(0.8)
{
	{
		r:robot
		a:place
		b:place
		r->a(at)
		a->b(near)
	}
	=>
	{
		r:robot
		a:place
		b:place
		r->b(at)
	}
}
"""


def test_non_integer_costs_are_scaled():
    g = parse_grammar(COSTS)  # slow costs 2.5, hop 1.25: two hops beat one slow move
    w = world("1:robot 2:place 3:place 4:place", "1->2(at) 2->3(near) 3->4(near)")
    m = parse_mission("{ 1:robot 4:place 1->4(at) }")
    native, fd = same_cost(g, w, m, expect=2.5)
    task = compile_pddl(g, w, m)
    assert task.cost_scale == 4 and "(increase (total-cost) 10)" in task.domain
    assert fd.pddl_cost == 10


UNSUPPORTED = """
types
{
	(robot)
}
===
wish : active(1)
{
	{
		r:robot
	}
	=>
	{
		r:robot
	}
	effect
	{
		(retype r robot)
	}
}
"""


def test_unsupported_feature():
    g, w, m = parse_grammar(UNSUPPORTED), world("1:robot"), parse_mission("{ 1:robot 1->1(likes) }")
    with pytest.raises(UnsupportedFeature, match="wish.*retype"):
        compile_pddl(g, w, m)
    fd = solve(g, w, m)
    assert fd.status is Status.UNSUPPORTED and "wish" in fd.message


def test_timeout(mug):
    fd = solve(*mug, time_limit=0.01)
    assert fd.status is Status.TIMEOUT


def _processes_in(directory: Path) -> list[int]:
    """The processes whose working directory is ``directory``."""
    pids = []
    for d in Path("/proc").iterdir():
        try:
            if d.name.isdigit() and Path(os.readlink(d / "cwd")) == directory:
                pids.append(int(d.name))
        except OSError:
            continue
    return pids


def test_a_run_past_its_time_limit_is_killed_at_the_limit(tmp_path):
    """tables-4 takes Fast Downward about 2 s: with 0.5 s, its process group is killed
    at the limit (the wait blocks and a timer kills; it does not poll) and the answer is
    TIMEOUT, with no process of it left a moment later."""
    from conftest import tables_case
    t0 = time.perf_counter()
    fd = solve(*tables_case(4), time_limit=0.5, pool={"lookFirstWall": 1, "detectObstacle": 4,
                                                        "detectObjectInTable": 4}, keep_dir=str(tmp_path))
    took = time.perf_counter() - t0
    assert fd.status is Status.TIMEOUT, fd.message
    assert "time limit" in fd.message
    assert took < 0.5 + 1.0
    # Killed processes of the group may take a moment to exit (the translator's memory).
    end = time.monotonic() + 2.0
    while (left := _processes_in(tmp_path.resolve())) and time.monotonic() < end:
        time.sleep(0.05)
    assert not left


ALIVE = """
types
{
	(thing)
}
===
kill : active(1)
{
	{
		a:thing
	}
	=>
	{
	}
}
mark : active(1)
{
	{
		a:thing
	}
	=>
	{
		a:thing
	}
	precondition
	{
		(forall x:thing (= x a))
	}
	effect
	{
		(flag a 2)
	}
}
"""


def test_effect_on_a_deleted_constant_is_dropped():
    # mark needs every other thing gone, so symbol 2 must be killed first, and
    # then the engine drops mark's link to it: unsolvable, in both planners.
    g, w = parse_grammar(ALIVE), world("1:thing 2:thing")
    m = parse_mission("{ 1:thing } precondition { (flag 1 2) }")
    assert plan(g, w, m).status.value == "unsolvable"
    fd = solve(g, w, m)
    assert fd.status is Status.UNSOLVABLE
    assert "(alive s2)" in fd.task.problem
    # With 2 alive the link is made.
    same_cost(g, world("2:thing"), parse_mission("{ 2:thing } precondition { (flag 2 2) }"), expect=1)


ORDER = """
types
{
	(node)
}
===
flip : active(1)
{
	{ a:node }
	=>
	{ a:node }
	effect
	{
		(and (on a a) (not (on a a)))
	}
}
slow : active(5)
{
	{ a:node }
	=>
	{ a:node a->a(on) }
}
"""


@pytest.mark.parametrize("header, cost", [("", 5), ("effect_order = deletes_first\n===\n", 1)])
def test_effect_literal_order_in_both_backends(header, cost):
    # In order (the original), flip's later deletion wins: only slow helps.
    g = parse_grammar(header + ORDER)
    native, fd = same_cost(g, world("1:node"), parse_mission("{ 1:node 1->1(on) }"), expect=cost)
    assert [s.rule for s in fd.steps] == (["slow"] if cost == 5 else ["flip"])


SPAWN = """
types
{
	(room)
	(thing)
}
===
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
look : active(3)
{
	{ t:thing }
	=>
	{ t:thing t->t(seen) }
}
"""


@pytest.mark.parametrize("header, cost", [("", 1), ("effect_domain = before\n===\n", 2)])
def test_effect_forall_over_created_symbols_in_both_backends(header, cost):
    # After the rewrite (the original) a new thing sees itself; before it, the
    # cheapest plan spawns twice (the second spawn's effect sees the first).
    g = parse_grammar(header + SPAWN)
    same_cost(g, world("1:room"), parse_mission("{ 1:room x:thing 1->x(has) x->x(seen) }"), expect=cost, pool=2)


def test_eq_in_an_effect_condition_in_both_backends():
    g = parse_grammar("""
types
{
	(obj)
}
===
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
    w = world("1:obj 2:obj", "1->1(reach) 2->2(reach)")
    native, fd = same_cost(g, w, parse_mission("{ 1:obj 2:obj 1->1(done) 1->1(reach) 2->2(reach)* }"), expect=1)
    assert "link-eq" not in compile_pddl(g, w, parse_mission("{ 1:obj 1->1(done) }")).domain


def test_a_combo_step_replays_by_its_own_bindings():
    # "only the second part" reaches the same state as "only the first": a
    # replay that skipped repeated states would not find the plan's own step.
    from agm.fastdownward import _replay_step
    from agm.rewrite import Engine, Step
    from agm.state import State
    g = parse_grammar("""
types
{
	(room)
	(thing)
}
===
spawn : active(1)
{
	{ r:room }
	=>
	{ r:room n:thing r->n(has) }
}
twice : active(1)
{
	spawn as first optional
	spawn as second optional
	where:
	first.r = second.r
}
""")
    eng = Engine(g)
    st = State.from_model(world("1:room"))
    apps = [b for b, _ in eng.combo_applications(eng.combos["twice"], st, dedupe=False)]
    second_only = next(b for b in apps if set(b) == {"second.r", "second.n"})
    nxt = _replay_step(eng, st, Step("twice", second_only))
    assert len(nxt.types) == 2 and (1, second_only["second.n"], "has") in nxt.links


# -- the pool's relaxed analysis against agm.heuristic's --------------------------------
#
# Both are relaxations of the real task, at different grains: agm.pddl.relaxed
# abstracts a state to "some symbol of type T" and "some link T1 -l-> T2" and
# checks a rule's nodes and links one by one; agm.heuristic abstracts symbols
# to nodes and joins a rule's nodes over its links.  Built without identity
# labels (no constants, no origins), agm.heuristic's nodes are exactly the
# types, so each of its facts, projected on types, is a fact the coarser
# analysis reaches too; every rule it applies, the coarser one applies; and a
# mission the coarser one finds unreachable, it finds unreachable.  (With
# identity labels it is not coarser: a retyped constant keeps every type it had,
# whereas per type a retyped symbol leaves its old type.)  The heuristic ignores
# dormancy, so it gets the selected dormant rules only once a rule it applies
# activates them (a combo's own activates included).


def _variables_only(m: Mission) -> Mission:
    """The mission pattern with its constants read as variables."""
    name = {n: f"c{n}" if is_int(n) else n for n in m.pattern.nodes}
    nodes = {name[n]: PatternNode(name[n], node.type) for n, node in m.pattern.nodes.items()}
    return Mission(Pattern(nodes, [PatternLink(name[l.src], name[l.dst], l.label, l.negated)
                                   for l in m.pattern.links]))


def _type_level_heuristic(sel):
    """agm.heuristic's relaxation of the selected rules, at the grain of
    types, and the rules it applies."""
    g, parts = sel.grammar, sel.combo_parts
    gated = {r.name for r in sel.rules if r.needs_activation and r.name not in parts}
    ungated = {r.name for r in sel.rules} - gated | {c.name for c in sel.combos} | parts
    woken: set[str] = set()
    while True:
        kept = {n: r for n, r in g.rules.items() if n in ungated | woken}
        h = RelaxedHeuristic(replace(g, rules=kept), _variables_only(sel.mission), sel.start)
        assert not h.consts and not h.origins
        applied = {r.name for r in sel.plain if r.name in kept and h._groundings(r.lhs)}
        activated = {a for n in applied for a in g.rules[n].activates}
        activated |= {a for c in sel.combos if any(p.rule in applied for p in c.parts) for a in c.activates}
        if gated & activated <= woken:
            return h, applied
        woken |= gated & activated


def check_relaxations_agree(g, w, m) -> None:
    try:
        task = compile_pddl(g, w, m)
    except UnsupportedFeature as e:  # e.g. an effect's retype, which only agm.heuristic models
        pytest.skip(f"no PDDL export: {e}")
    sel = select(g, w, m)
    analysis = relaxed_analysis(sel)
    h, applied = _type_level_heuristic(sel)
    types = {f[1] for f in analysis.cost if f[0] == "T"}
    assert {f[2] for f in h.reach if f[0] == "T"} <= types
    for f in (f for f in h.reach if f[0] == "L"):
        ends = [h.t_by_label.get(f[1], ()), h.t_by_label.get(f[3], ())]  # none: no symbol is there
        assert not all(ends) or any(("L", f[2], a, b) in analysis.cost for a in ends[0] for b in ends[1]), f
    assert applied <= analysis.applicable
    if not analysis.reachable:
        assert h.hmax(sel.start) == math.inf
    # The pool: sized by the analysis, only for creating rules it applies, none when unreachable.
    assert task.estimated == analysis.instances == estimate_pool(g, w, m)
    assert task.relaxed_reachable == analysis.reachable
    assert set(analysis.instances) <= set(sel.creating) & analysis.applicable
    assert all(n > 0 for n in analysis.instances.values())
    assert analysis.reachable or not analysis.instances
    assert task.pool == task.estimated_pool


def _relaxation_cases():
    g, p = ROOT / "grammars", ROOT / "grammars" / "phenomena"
    cases = [(f"grammars-{n}", g / n, g / "mug-world.xml", g / "mug-mission.aggt", [])
             for n in ("mug.aggl", "mug-sim.aggl", "mug-rooms.aggl")]
    cases += [(f"phenomena-{m}", p / f"{m.split('-')[0]}.aggl", p / f"{m.split('-')[0]}-world.xml", p / f"{m}.aggt", [])
              for m in ("body-mission", "context-chair", "context-table", "covert-mission", "tabletop-mission")]
    constructs = sorted((ROOT / "tests" / "conformance" / "constructs").glob("*/grammar.aggl"))
    cases += [(f"construct-{f.parent.name}", f, f.parent / "world.xml", f.parent / "mission.aggt", [])
              for f in constructs]
    recorded = json.loads((ROOT / "tests" / "conformance" / "original.json").read_text())["corpus"]
    cases += [(f"corpus-{c['case']}", *(CORPUS / c[k] for k in ("grammar", "world", "mission")),
               [str(CORPUS / i) for i in c.get("include", [])]) for c in recorded]
    return cases


@pytest.mark.parametrize("case", _relaxation_cases(), ids=lambda c: c[0])
def test_pool_analysis_is_coarser_than_the_heuristics_relaxation(case):
    name, grammar, world, mission, include = case
    if name.startswith("corpus-") and not CORPUS.is_dir():
        pytest.skip(f"the corpus is not at {CORPUS}")
    try:
        pb = load_problem(grammar, world, mission, include)
    except (GrammarError, ModelError, MissionError) as e:
        pytest.skip(f"the case does not load: {e}")
    check_relaxations_agree(pb.grammar, pb.world, pb.mission)


@pytest.mark.parametrize("text, symbols, links, mission, reachable", [
    (CREATE, "1:robot", "", "{ 1:robot a:cup a->1(owns) }", False),
    (CREATE, "1:robot", "", THREE_CUPS, True),
    (RETYPE, "1:truck 2:hangar 3:city", "1->2(at)", "{ 1:plane 3:city 1->3(at) }", True),
    (EFFECT, "1:robot 2:room 3:room 4:item", "1->2(in) 2->3(door) 4->2(in)", "{ 3:room 4:item 4->3(in) }", True),
    ("dormant = enforced\n===\n" + DORMANT, "1:robot 2:room 3:room", "1->2(in)", "{ 1:robot 3:room 1->3(in) }",
     True),
    (COMBO, "1:robot 2:room 3:room 4:room", "1->2(in) 2->3(door) 3->4(door)", "{ 1:robot 4:room 1->4(in) }", True),
    (SPAWN, "1:room", "", "{ 1:room x:thing 1->x(has) x->x(seen) }", True),
], ids=["unreachable", "create", "retype", "effect", "dormant", "combo", "spawn"])
def test_pool_analysis_is_coarser_than_the_heuristics_relaxation_by_feature(text, symbols, links, mission, reachable):
    g, w, m = parse_grammar(text), world(symbols, links), parse_mission(mission)
    check_relaxations_agree(g, w, m)
    assert relaxed_analysis(select(g, w, m)).reachable is reachable
