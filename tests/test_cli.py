"""The ``agm`` command, run as a user would: real processes, real files."""

import json

from harness import GRAMMARS, agm

G, W, M = (str(GRAMMARS / f) for f in ("mug.aggl", "mug-world.xml", "mug-mission.aggt"))


def test_plan_text_and_json():
    p = agm("plan", G, W, M)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.strip().splitlines()
    assert lines[0].startswith("# plan: 14 steps, cost 15")
    assert lines[1] == "modelYaw@{'f': '2', 'r': '1'}"
    p = agm("plan", G, W, M, "--json")
    out = json.loads(p.stdout)
    assert out["status"] == "solved" and out["cost"] == 15 and isinstance(out["seconds"], float)
    assert out["plan"][0] == {"rule": "modelYaw", "params": {"r": 1, "f": 2}}
    assert len(out["plan"]) == 14


def test_plan_outcomes_have_their_own_exit_codes(tmp_path):
    unsolvable = tmp_path / "m.aggt"
    unsolvable.write_text("{ 1:robot 2:room t:table 2->t(in) }")  # rooms are never in tables
    p = agm("plan", G, W, str(unsolvable), "--json")
    assert p.returncode == 3 and json.loads(p.stdout)["status"] == "unsolvable"
    bad = tmp_path / "bad.aggt"
    bad.write_text("{ 1:robot\n 1->(in) }")
    p = agm("plan", G, W, str(bad))
    assert p.returncode == 2 and f"{bad}:2:" in p.stderr and "syntax error" in p.stderr
    missing = tmp_path / "missing.aggt"
    missing.write_text("{ 99:robot }")
    p = agm("plan", G, W, str(missing))
    assert p.returncode == 2 and "mission constant 99 is not a symbol of the world" in p.stderr
    p = agm("plan", G, str(tmp_path / "nope.xml"), M)
    assert p.returncode == 2 and "cannot read world file" in p.stderr


def test_plan_time_limit_exit_code(tmp_path):
    g = tmp_path / "g.aggl"
    g.write_text("name=g\n===\nmore : active(1)\n{\n{ r:room }\n=>\n{ r:room o:obstacle o->r(in) }\n}\n")
    w = tmp_path / "w.xml"
    w.write_text('<AGMModel><symbol id="1" type="room"/></AGMModel>')
    m = tmp_path / "m.aggt"
    m.write_text("{ 1:room a:obstacle b:obstacle a->1(in) b->1(in)* }")
    p = agm("plan", str(g), str(w), str(m), "--time-limit", "0.5", "--max-new-symbols", "1000000000", "--json")
    assert p.returncode == 4 and json.loads(p.stdout)["status"] == "timeout"
    p = agm("plan", str(g), str(w), str(m), "--max-new-symbols", "5", "--json")
    assert p.returncode == 6 and json.loads(p.stdout)["status"] == "bound reached", p.stdout
    p = agm("plan", str(g), str(w), str(m), "--max-new-symbols", "0")
    assert p.returncode == 2 and "positive integer" in p.stderr


def test_verify(tmp_path):
    after = tmp_path / "after.xml"
    after.write_text('<AGMModel><symbol id="1" type="robot"/><symbol id="2" type="floor"/>'
                     '<link src="1" dst="2" label="in"/><link src="1" dst="2" label="yaw"/></AGMModel>')
    p = agm("verify", G, W, str(after))
    assert p.returncode == 0 and "valid: 1 step" in p.stdout and "modelYaw" in p.stdout
    p = agm("verify", G, W, str(after), "--json")
    out = json.loads(p.stdout)
    assert out["valid"] is True and out["steps"][0]["rule"] == "modelYaw" and "seconds" in out
    wrong = tmp_path / "wrong.xml"
    wrong.write_text('<AGMModel><symbol id="1" type="robot"/><symbol id="2" type="room"/>'
                     '<link src="1" dst="2" label="in"/></AGMModel>')
    p = agm("verify", G, W, str(wrong), "--json")
    assert p.returncode == 1
    out = json.loads(p.stdout)
    assert out["valid"] is False and "symbol 2" in out["reason"]


def test_pddl_export(tmp_path):
    p = agm("pddl", G, W, M, "-o", str(tmp_path / "out"))
    assert p.returncode == 0, p.stderr
    domain = (tmp_path / "out" / "domain.pddl").read_text()
    problem = (tmp_path / "out" / "problem.pddl").read_text()
    assert "(define (domain" in domain and "modelyaw" in domain.lower()
    assert "(define (problem" in problem and "exists" not in problem


def test_check(tmp_path):
    p = agm("check", G, "--world", W)
    assert p.returncode == 0 and "10 rules" in p.stdout and "0 finding(s)" in p.stdout
    g = tmp_path / "g.aggl"
    g.write_text("name=g\n===\ntypes\n{\n(robot)\n(ghost)\n(bird)\n}\n===\n"
                 "idle : active(1)\n{\n{ r:robot }\n=>\n{ r:robot }\n}\n"
                 "fly : active(1)\n{\n{ b:bird }\n=>\n{ b:bird b->b(flying) }\n}\n")
    w = tmp_path / "w.xml"
    w.write_text('<AGMModel><symbol id="1" type="robot"/></AGMModel>')
    p = agm("check", str(g), "--world", str(w), "--json")
    kinds = {(f["kind"], f["subject"]) for f in json.loads(p.stdout)["findings"]}
    assert kinds == {("unused-type", "ghost"), ("no-effect", "idle"), ("never-fires", "fly")}
    p = agm("check", str(g), "--strict")
    assert p.returncode == 1


def test_bad_grammar_reports_where(tmp_path):
    g = tmp_path / "g.aggl"
    g.write_text("name=g\n===\nr : active(1)\n{\n{ a:x }\n=>\n{ a:x\n")
    p = agm("check", str(g))
    assert p.returncode == 2 and f"{g}:7:" in p.stderr and "expected" in p.stderr


def test_plan_with_fast_downward_backend_agrees():
    p = agm("plan", G, W, M, "--backend", "fd", "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["status"] == "solved" and out["cost"] == 15 and len(out["plan"]) == 14
    assert out["backend"] == "fd"


def test_world_and_mission_types_that_cannot_match_are_bad_input_not_unsolvable(tmp_path):
    g = tmp_path / "g.aggl"
    g.write_text("name=g\n===\ntypes\n{\n(room)\n(thing)\n(box : thing)\n}\n===\n"
                 "pack : active(1)\n{\n{ r:room t:thing }\n=>\n{ r:room t:box }\n}\n")
    w = tmp_path / "w.xml"
    m = tmp_path / "m.aggt"
    w.write_text('<AGMModel><symbol id="1" type="room"/><symbol id="2" type="tabel"/></AGMModel>')
    m.write_text("{ 1:room }")
    p = agm("plan", str(g), str(w), str(m))
    assert p.returncode == 2 and "symbol 2 ('tabel'): type not declared" in p.stderr, p.stderr
    w.write_text('<AGMModel><symbol id="1" type="room"/><symbol id="2" type="thing"/></AGMModel>')
    m.write_text("{ 2:room }")
    p = agm("plan", str(g), str(w), str(m))
    assert p.returncode == 2 and "constant 2 is a 'room'" in p.stderr and "no rule can make it one" in p.stderr
    m.write_text("{ 2:box }")  # a rule retypes things into boxes: a fine mission
    p = agm("plan", str(g), str(w), str(m), "--json")
    assert p.returncode == 0 and [s["rule"] for s in json.loads(p.stdout)["plan"]] == ["pack"]


def test_check_finds_labels_never_created_and_readings_that_depend_on_the_header(tmp_path):
    g = tmp_path / "g.aggl"
    body = ("types\n{\n(obj)\n}\n===\n"
            "settle : active(1)\n{\n{ a:obj }\n=>\n{ a:obj a->a(done) a->a(busy)* }\n"
            "effect { (forall x:obj (when (not (same a x)) (and (mark x x) (not (mark x x))))) }\n}\n")
    g.write_text("name=g\n===\n" + body)
    m = tmp_path / "m.aggt"
    m.write_text("{ x:obj x->x(ready) }")
    p = agm("check", str(g), "--mission", str(m), "--json")
    findings = json.loads(p.stdout)["findings"]
    found = {(f["kind"], f["subject"]): f["message"] for f in findings}
    # A label only ever tested (as '(eq a b)' once was, read as a link) is named with where it is tested.
    assert "effect condition of rule 'settle'" in found[("never-created", "same")]
    assert "mission" in found[("never-created", "ready")]
    msgs = [f["message"] for f in findings if f["kind"] == "semantics"]
    assert any("stars RHS link a->a(busy)" in v and "rhs_negated" in v for v in msgs), msgs
    assert any("adds a 'mark' link and later deletes one" in v for v in msgs), msgs
    g.write_text("name=g\n===\n" + body.replace("a->a(busy)* ", ""))
    p = agm("check", str(g), "--json")
    msgs = [f["message"] for f in json.loads(p.stdout)["findings"] if f["kind"] == "semantics"]
    assert len(msgs) == 1  # the effect's order is still the grammar's choice
