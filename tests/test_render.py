"""agm render: graphviz pictures of rules, grammars, models, missions and plans,
made with the real dot program; what a rule does is marked in the source
(an SVG class and a colour per node and link) and the CLI's errors exit 2."""

from __future__ import annotations

import re
import shutil

import pytest
from conftest import GRAMMARS, grammar

from agm import parse_grammar, render
from agm.cli import main
from agm.planner import plan
from agm.plans import format_plan
from agm.problem import load_problem

pytestmark = pytest.mark.skipif(shutil.which("dot") is None, reason="graphviz's dot program is not installed")

MUG, WORLD, MISSION = (str(GRAMMARS / f) for f in ("mug.aggl", "mug-world.xml", "mug-mission.aggt"))

CHANGE = """
change : active(1) success(0.5)
{
	{
		a:robot(0,0)
		b:table(100,0)
		c:mug(0,100)
		a->b(near)
		a->b(holds)
		a->c(sees)*
	}
	=>
	{
		a:robot(0,0)
		b:chair(100,0)
		d:box(0,100)
		a->b(holds)
		a->d(holds)
		a->b(broken)*
	}
}
pair : active(2)
{
	change as one
	change as two optional
	where:
	one.a = two.a
}
"""


def node_attrs(source: str, name: str) -> str:
    m = re.search(rf"^\s*{re.escape(name)} \[(.*?)\]$", source, re.M | re.S)
    assert m, f"no node {name} in\n{source}"
    return m.group(1)


def edge_attrs(source: str, src: str, dst: str, label: str) -> str:
    for m in re.finditer(rf"^\s*{re.escape(src)} -> {re.escape(dst)} \[(.*?)\]$", source, re.M | re.S):
        if re.search(rf'label="?{re.escape(label)}"?[ \]]', m.group(1) + "]"):
            return m.group(1)
    raise AssertionError(f"no edge {src} -> {dst} ({label}) in\n{source}")


def role(attrs: str) -> str:
    return re.search(r"class=(\w+)", attrs).group(1)


@pytest.fixture(scope="module")
def mug_plan():
    pb = load_problem(MUG, WORLD, MISSION)
    return pb, plan(pb.grammar, pb.world, pb.mission).steps


def test_rule_marks_what_is_created_deleted_and_retyped():
    g = grammar(CHANGE)
    src = render.rule_graph(g.rules["change"]).source
    assert role(node_attrs(src, "rL_a")) == "kept" and role(node_attrs(src, "rR_a")) == "kept"
    c = node_attrs(src, "rL_c")
    assert role(c) == "deleted" and render.STYLE["deleted"][1] in c
    d = node_attrs(src, "rR_d")
    assert role(d) == "created" and render.STYLE["created"][1] in d
    assert role(node_attrs(src, "rL_b")) == "retyped"
    rb = node_attrs(src, "rR_b")
    assert role(rb) == "retyped" and "table → chair" in rb and render.STYLE["retyped"][1] in rb
    assert role(edge_attrs(src, "rL_a", "rL_b", "near")) == "deleted"
    assert role(edge_attrs(src, "rR_a", "rR_d", "holds")) == "created"
    assert role(edge_attrs(src, "rR_a", "rR_b", "holds")) == "kept"
    sees = edge_attrs(src, "rL_a", "rL_c", "¬sees")            # must be absent: a condition only
    assert role(sees) == "absent" and "dashed" in sees
    assert role(edge_attrs(src, "rR_a", "rR_b", "¬broken")) == "created"  # the original ignores the star
    absent = parse_grammar("name=t\nrhs_negated = absent\n===\n" + CHANGE)
    src = render.rule_graph(absent.rules["change"]).source
    assert role(edge_attrs(src, "rR_a", "rR_b", "¬broken")) == "deleted"  # opted in: removed if present
    assert "cluster_rL" in src and "cluster_rR" in src and "⇒" in src
    assert "legend" in src and "retyped (old → new)" in src
    assert "change   [active(1), cost 1, success 0.5]" in src


def test_grammar_svg_has_every_rule_and_png_is_a_png(tmp_path):
    g = grammar(CHANGE)
    svg = render.to_bytes(render.grammar_graph(g), "svg").decode()
    assert svg.lstrip().startswith("<?xml") and "<svg" in svg
    for name in ("change", "pair"):
        assert name in svg
    assert 'class="node created"' in svg and 'class="node deleted"' in svg and 'class="node retyped"' in svg
    assert "change as one" in svg and "two optional" not in svg and "(optional)" in svg  # the combo, as a note
    out = render.save(render.grammar_graph(g), tmp_path / "sub" / "g.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_renders_the_paper_grammar_to_svg_png_and_dot(tmp_path, capsys):
    assert main(["render", MUG, "-o", str(tmp_path / "mug.svg")]) == 0
    svg = (tmp_path / "mug.svg").read_text()
    mug = load_problem(MUG, WORLD).grammar
    assert all(f">{name}" in svg for name in mug.rules), "every rule's name is in the picture"
    assert 'class="node created"' in svg and "notWall → wall" in svg
    assert main(["render", MUG, "-o", str(tmp_path / "mug.png")]) == 0
    assert (tmp_path / "mug.png").read_bytes()[:4] == b"\x89PNG"
    capsys.readouterr()
    assert main(["render", MUG, "--rule", "modelWall"]) == 0    # no -o: the dot source
    out = capsys.readouterr().out
    assert out.startswith("digraph rule_modelWall") and "notWall → wall" in out
    assert main(["render", MUG, "--rule", "lookFirstWall", "--editor-layout", "-o", str(tmp_path / "e.dot")]) == 0
    ed = (tmp_path / "e.dot").read_text()
    assert 'pos="0,-150!"' in ed and "inputscale=72" in ed  # the editor's f:floor(0,150), pinned
    assert render.rule_graph(mug.rules["lookFirstWall"], editor=True).engine == "neato"
    assert b"<svg" in render.to_bytes(render.rule_graph(mug.rules["lookFirstWall"], editor=True), "svg")


def test_world_and_mission_pictures(tmp_path, capsys):
    assert main(["render", WORLD]) == 0
    src = capsys.readouterr().out
    assert src.startswith("digraph model") and "1\nrobot" in src and "2\nfloor" in src
    assert main(["render", MISSION, "-o", str(tmp_path / "m.dot")]) == 0
    m = (tmp_path / "m.dot").read_text()
    assert role(node_attrs(m, "m1")) == "constant" and role(node_attrs(m, "m2")) == "constant"
    t = node_attrs(m, "mt")
    assert role(t) == "variable" and "dashed" in t
    assert role(node_attrs(m, "mm")) == "variable"
    # the older XML mission form is told from a world by loading it
    xml = tmp_path / "target.xml"
    xml.write_text('<AGMModel><symbol id="1" type="robot"/><symbol id="x" type="room"/>'
                   '<link src="1" dst="x" label="in"/></AGMModel>')
    kind, mission = render.load_any(xml)
    assert kind == "mission" and mission.variables == ["x"]
    assert render.load_any(WORLD)[0] == "world" and render.load_any(MUG)[0] == "grammar"


def test_plan_is_the_sequence_of_models_it_goes_through(tmp_path, mug_plan):
    pb, steps = mug_plan
    models = render.plan_models(pb.grammar, pb.world, steps)
    assert len(models) == len(steps) + 1 == 15
    assert sorted(s.type for s in models[-1].symbols.values()) == \
        ["mug", "robot", "room", "table", "wall", "wall", "wall", "wall"]
    src = render.plan_graph(pb.grammar, pb.world, steps).source
    assert "initial model" in src and "14. modelMugInTable(o=8, r=1, t=7)" in src
    assert role(node_attrs(src, "p2_3")) == "created"          # lookFirstWall creates the walls
    w = node_attrs(src, "p3_3")
    assert role(w) == "retyped" and "notWall → wall" in w     # modelWall measures wall 3
    assert role(node_attrs(src, "p4_3")) == "kept"
    # planned here, or read from a .plan file: the same picture
    assert main(["render", "--plan", MUG, WORLD, MISSION, "-o", str(tmp_path / "p.svg")]) == 0
    svg = (tmp_path / "p.svg").read_text()
    assert "1. modelYaw(f=2, r=1)" in svg and "14. modelMugInTable" in svg
    (tmp_path / "mug.plan").write_text(format_plan(steps))
    assert main(["render", "--plan", MUG, WORLD, str(tmp_path / "mug.plan"), "-o", str(tmp_path / "q.dot")]) == 0
    assert "14. modelMugInTable(o=8, r=1, t=7)" in (tmp_path / "q.dot").read_text()


def test_errors_are_clear_and_exit_2(tmp_path, capsys, monkeypatch):
    def fails(*argv, match):
        assert main(["render", *argv]) == 2
        err = capsys.readouterr().err
        assert re.search(match, err), err

    fails(MUG, "-o", str(tmp_path / "x.jpg"), match=r"unknown picture format '\.jpg'; use one of \.svg")
    fails(MUG, "-o", str(tmp_path / "noext"), match=r"unknown picture format '\(no extension\)'")
    fails(str(tmp_path / "missing.aggl"), match=r"missing\.aggl: cannot read")
    bad = tmp_path / "bad.aggl"
    bad.write_text("name=x\n===\nr : active(1)\n{\n {\n  a:robot\n }\n =>\n {\n  a:robot(\n }\n}\n")
    fails(str(bad), match=r"bad\.aggl:\d+")
    fails(MUG, "--rule", "nope", match=r"no rule named 'nope' \(rules: modelYaw")
    fails(WORLD, "--rule", "modelYaw", match=r"--rule needs a grammar; .* is a world")
    fails(MUG, WORLD, match="give one GRAMMAR, WORLD or MISSION file")
    fails("--plan", MUG, WORLD, match=r"--plan takes GRAMMAR WORLD and a MISSION")
    steps = tmp_path / "wrong.plan"
    steps.write_text("modelYaw@{'r': '1', 'f': '5'}\n")
    fails("--plan", MUG, WORLD, str(steps), match=r"plan step 1 \(modelYaw@.*\) does not apply")
    fails(str(steps), match=r"a plan is drawn with --plan GRAMMAR WORLD wrong\.plan")
    monkeypatch.setenv("PATH", str(tmp_path))                 # no dot on PATH
    fails(MUG, "-o", str(tmp_path / "x.svg"), match=r"graphviz's 'dot' program was not found")
    assert not (tmp_path / "x.svg").exists()
    assert main(["render", MUG, "-o", str(tmp_path / "x.dot")]) == 0  # the source needs no dot


def test_unsolvable_plan_exits_like_agm_plan(tmp_path, capsys):
    mission = tmp_path / "never.aggt"
    mission.write_text("{\n 1:robot\n 2:floor\n 1->2(flies)\n}\n")
    assert main(["render", "--plan", MUG, WORLD, str(mission)]) == 3
    assert "no plan (unsolvable)" in capsys.readouterr().err
