"""Hostile input is refused where it enters, naming what and where, before it can break a
component later (issue 10): ids that would overflow the wire, worlds nested too deeply."""

import subprocess
import sys
from pathlib import Path

import pytest

from agm.model import MAX_ID, ModelError, WorldModel
from agm.runtime.protocol import ProtocolError, decode_proposal, encode_plan, pack
from agm.worldio import WorldFileError, world_from_json, world_from_xml

ROOT = Path(__file__).resolve().parent.parent


def test_a_proposal_with_ids_near_2_64_is_malformed_not_accepted():
    """It used to be accepted; then encoding the next plan overflowed and planning died."""
    payload = pack({"agent": "a", "base_version": 0,
                    "model": {"version": 0, "symbols": [{"id": 2**64 - 1, "type": "robot"}], "links": []}})
    with pytest.raises(ProtocolError, match=r"proposal.model.symbols\[0\]: symbol id 18446744073709551615 is out"):
        decode_proposal(payload)


def test_the_largest_id_still_leaves_room_for_every_created_symbol_on_the_wire():
    from agm.plans import Status, Step
    from agm.runtime.protocol import PlanMsg, decode_plan
    m = WorldModel()
    m.add_symbol(MAX_ID, "robot")
    with pytest.raises(ModelError, match="out of range"):
        m.add_symbol(MAX_ID + 1, "robot")
    step = Step("grow", {"r": MAX_ID, "new": m.next_id() + 1000})
    assert decode_plan(encode_plan(PlanMsg(Status.SOLVED, [step], 1.0, model_version=MAX_ID))).steps == [step]


def test_a_world_file_with_such_an_id_is_a_load_error_naming_the_file(tmp_path):
    with pytest.raises(WorldFileError, match=r"big.xml:1: symbol id 18446744073709551615"):
        world_from_xml('<AGMModel><symbol id="18446744073709551615" type="robot"/></AGMModel>', "big.xml")
    g = ROOT / "grammars" / "mug.aggl"
    w = tmp_path / "big.xml"
    w.write_text('<AGMModel><symbol id="18446744073709551615" type="robot"/></AGMModel>')
    mission = ROOT / "grammars" / "mug-mission.aggt"
    r = subprocess.run([sys.executable, "-m", "agm.cli", "plan", str(g), str(w), str(mission)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and "out of range" in r.stderr and "Traceback" not in r.stderr


def test_a_json_world_nested_too_deeply_is_a_load_error_not_a_recursion_error():
    with pytest.raises(WorldFileError, match="deep.json: JSON nested too deeply"):
        world_from_json("[" * 100000 + "]" * 100000, "deep.json")


def test_a_mission_or_grammar_nested_too_deeply_is_a_load_error_not_a_crash(tmp_path):
    """They raised RecursionError (exit 70, and no reply on the wire)."""
    from agm.aggl import GrammarError, parse_grammar, parse_mission
    deep = "(not " * 5000 + "(in 1 1)" + ")" * 5000
    with pytest.raises(GrammarError, match="deep.aggt: mission precondition nested too deeply"):
        parse_mission("{ 1:robot }\nprecondition\n{\n" + deep + "\n}\n", "deep.aggt")
    rule = "r : active(1)\n{\n{ a:robot }\n=>\n{ a:robot }\nprecondition\n{\n" + deep.replace("1 1", "a a") + \
        "\n}\n}\n"
    with pytest.raises(GrammarError, match="deep.aggl: formulas nested too deeply"):
        parse_grammar("name=g\n===\n" + rule, "deep.aggl")
    mission = tmp_path / "deep.aggt"
    mission.write_text("{ 1:robot }\nprecondition\n{\n" + deep + "\n}\n")
    r = subprocess.run([sys.executable, "-m", "agm.cli", "plan", str(ROOT / "grammars" / "mug.aggl"),
                        str(ROOT / "grammars" / "mug-world.xml"), str(mission)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and "nested too deeply" in r.stderr and "Traceback" not in r.stderr
