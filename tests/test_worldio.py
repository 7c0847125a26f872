"""World models: the XML format of the original, JSON, msgpack; clear errors."""

import msgpack
import pytest

from agm.model import ModelError, WorldModel, without_geometry
from agm.worldio import (
    WorldFileError,
    load_world,
    save_world,
    world_from_json,
    world_from_msgpack,
    world_from_xml,
    world_to_json,
    world_to_msgpack,
    world_to_xml,
)

XML = """<AGMModel>
	<symbol id="1" type="robot" x="10" y="20">
		<attribute key="name" value="shelly &amp; co" />
	</symbol>
	<symbol id="2" type="room" />
	<link src="1" dst="2" label="in">
		<linkAttribute key="since" value="t0" />
	</link>
	<link src="1" dst="2" label="knows" />
</AGMModel>
"""


def sample() -> WorldModel:
    return world_from_xml(XML)


def test_xml_reads_symbols_attributes_and_parallel_links():
    m = sample()
    assert m.symbols[1].type == "robot" and m.symbols[1].attributes == {"name": "shelly & co"}
    assert set(m.links) == {(1, 2, "in"), (1, 2, "knows")}
    assert m.links[(1, 2, "in")].attributes == {"since": "t0"}


@pytest.mark.parametrize("dump,load", [(world_to_xml, world_from_xml), (world_to_json, world_from_json),
                                       (world_to_msgpack, world_from_msgpack)])
def test_round_trips(dump, load):
    m = sample()
    m.version = 7 if dump is not world_to_xml else 0
    again = load(dump(m))
    assert again.symbols == m.symbols and again.links == m.links
    if dump is not world_to_xml:
        assert again.version == 7


def test_files_by_extension(tmp_path):
    m = sample()
    for name in ("w.xml", "w.json"):
        save_world(m, tmp_path / name)
        assert load_world(tmp_path / name).same_structure(m)


def test_malformed_xml_names_file_and_line(tmp_path):
    f = tmp_path / "bad.xml"
    f.write_text("<AGMModel>\n<symbol id='1' type='robot'>\n</AGMModel>\n")
    with pytest.raises(WorldFileError, match=r"bad.xml:3:\d+: malformed XML: mismatched tag"):
        load_world(f)


@pytest.mark.parametrize("body,message", [
    ('<symbol id="x" type="robot"/>', r":2: symbol id 'x' is not an integer id"),
    ('<symbol id="1"/>', r":2: symbol 1 has no type"),
    ('<symbol id="1" type="a"/>\n<symbol id="1" type="b"/>', r":3: duplicate symbol id 1"),
    ('<symbol id="1" type="a"/>\n<link src="1" dst="9" label="l"/>', r":3: link 1->9\(l\) refers to missing symbol 9"),
    ('<thing/>', r":2: unexpected <thing> in <AGMModel>"),
])
def test_bad_world_content(body, message):
    with pytest.raises(WorldFileError, match=message):
        world_from_xml("<AGMModel>\n" + body + "\n</AGMModel>", "w.xml")


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(WorldFileError, match="cannot read world file"):
        load_world(tmp_path / "nope.xml")


@pytest.mark.parametrize("payload,message", [
    (b"\xc1\xc1garbage", "not valid msgpack"),
    (msgpack.packb([1, 2]), "expected a mapping"),
    (msgpack.packb({"symbols": [{"id": "1", "type": "robot"}]}), r"symbols\[0\]\.id: expected int"),
    (msgpack.packb({"symbols": [{"id": 1}]}), r"symbols\[0\]: missing 'type'"),
    (msgpack.packb({"symbols": [], "links": [{"src": 1, "dst": 2, "label": "x"}]}), r"links\[0\]: link 1->2"),
    (msgpack.packb({"version": "3"}), r"version: expected an integer"),
    (msgpack.packb({"symbols": [{"id": 1, "type": "r", "attributes": {"pose": 3}}]}),
     r"symbols\[0\]\.attributes\.pose: expected a string"),
    (msgpack.packb({"symbols": {}}), r"payload\.symbols: expected a list"),
])
def test_bad_payloads_name_the_bad_part(payload, message):
    with pytest.raises(ModelError, match=message):
        world_from_msgpack(payload)


def test_truncated_payload():
    data = world_to_msgpack(sample())
    with pytest.raises(ModelError, match="not valid msgpack"):
        world_from_msgpack(data[: len(data) // 2])


def test_geometric_links_and_their_symbols_are_left_out_of_planning():
    m = WorldModel()
    for i, t in [(1, "robot"), (2, "room"), (3, "transform"), (4, "transform")]:
        m.add_symbol(i, t)
    m.add_link(1, 2, "in")
    m.add_link(2, 3, "RT")
    m.add_link(3, 4, "RT")
    m.add_link(1, 4, "RT")
    v = without_geometry(m)
    assert set(v.symbols) == {1, 2} and set(v.links) == {(1, 2, "in")}
