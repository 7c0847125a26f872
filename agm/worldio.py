"""Reading and writing world models: the original AGM XML format, JSON, msgpack.

The XML reader keeps line numbers so that a bad file is reported as
``file:line: what is wrong``.  Symbol ids in the XML are strings; in a world
they must be integers (targets, which allow variable ids, are read by
``agm.mission``).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from xml.parsers import expat

import msgpack

from .model import ModelError, WorldModel

_XML_ESCAPES = str.maketrans({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "\n": "&#10;",
                              "\r": "&#13;", "\t": "&#9;"})


def quoteattr(value: str) -> str:
    """``value`` as a double-quoted XML attribute (xml.sax.saxutils pulls in
    urllib and http at import: 40 ms of every ``agm`` command)."""
    return '"' + value.translate(_XML_ESCAPES) + '"'

# Editor coordinates of the original AGGLEditor; not part of the model.
EDITOR_KEYS = ("x", "y")


class WorldFileError(ModelError):
    """A world file could not be read; the message names file and line."""


@dataclass
class XmlElement:
    tag: str
    attrs: dict[str, str]
    line: int
    children: list[XmlElement] = field(default_factory=list)


def parse_xml(text: str, source: str = "<string>") -> XmlElement:
    """Parse XML into a small tree that remembers line numbers."""
    parser = expat.ParserCreate()
    root: list[XmlElement] = []
    stack: list[XmlElement] = []

    def start(tag: str, attrs: dict[str, str]) -> None:
        el = XmlElement(tag, dict(attrs), parser.CurrentLineNumber)
        if stack:
            stack[-1].children.append(el)
        else:
            root.append(el)
        stack.append(el)

    def end(tag: str) -> None:
        stack.pop()

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(text, True)
    except expat.ExpatError as e:
        why = expat.ErrorString(e.code)
        raise WorldFileError(f"{source}:{e.lineno}:{e.offset + 1}: malformed XML: {why}") from None
    if not root:
        raise WorldFileError(f"{source}: no XML element found")
    return root[0]


def _int_id(value: str | None, what: str, source: str, line: int) -> int:
    if value is None:
        raise WorldFileError(f"{source}:{line}: {what} is missing")
    try:
        return int(value.strip())
    except ValueError:
        raise WorldFileError(f"{source}:{line}: {what} {value!r} is not an integer id") from None


def _attributes(el: XmlElement, child_tag: str, source: str) -> dict[str, str]:
    out = {}
    for c in el.children:
        if c.tag != child_tag:
            raise WorldFileError(f"{source}:{c.line}: unexpected <{c.tag}> inside <{el.tag}>")
        if "key" not in c.attrs or "value" not in c.attrs:
            raise WorldFileError(f"{source}:{c.line}: <{child_tag}> needs 'key' and 'value'")
        out[c.attrs["key"]] = c.attrs["value"]
    return out


def world_from_xml(text: str, source: str = "<string>") -> WorldModel:
    root = parse_xml(text, source)
    if root.tag != "AGMModel":
        raise WorldFileError(f"{source}:{root.line}: expected <AGMModel>, found <{root.tag}>")
    model = WorldModel(int(root.attrs.get("version", 0) or 0))
    pending_links = []
    for el in root.children:
        if el.tag == "symbol":
            sid = _int_id(el.attrs.get("id"), "symbol id", source, el.line)
            stype = el.attrs.get("type", "").strip()
            if not stype:
                raise WorldFileError(f"{source}:{el.line}: symbol {sid} has no type")
            try:
                model.add_symbol(sid, stype, _attributes(el, "attribute", source))
            except ModelError as e:
                raise WorldFileError(f"{source}:{el.line}: {e}") from None
        elif el.tag == "link":
            pending_links.append(el)
        else:
            raise WorldFileError(f"{source}:{el.line}: unexpected <{el.tag}> in <AGMModel>")
    # Links may precede the symbols they join in hand-written files.
    for el in pending_links:
        src = _int_id(el.attrs.get("src"), "link src", source, el.line)
        dst = _int_id(el.attrs.get("dst"), "link dst", source, el.line)
        label = el.attrs.get("label", "").strip()
        try:
            model.add_link(src, dst, label, _attributes(el, "linkAttribute", source))
        except ModelError as e:
            raise WorldFileError(f"{source}:{el.line}: {e}") from None
    return model


def world_to_xml(model: WorldModel) -> str:
    lines = ["<AGMModel>"]
    for s in sorted(model.symbols.values(), key=lambda s: s.id):
        attrs = s.attributes
        if not attrs:
            lines.append(f'\t<symbol id="{s.id}" type={quoteattr(s.type)} />')
            continue
        lines.append(f'\t<symbol id="{s.id}" type={quoteattr(s.type)}>')
        for k, v in sorted(attrs.items()):
            lines.append(f"\t\t<attribute key={quoteattr(k)} value={quoteattr(v)} />")
        lines.append("\t</symbol>")
    for l in sorted(model.links.values(), key=lambda l: l.key):
        head = f'\t<link src="{l.src}" dst="{l.dst}" label={quoteattr(l.label)}'
        if not l.attributes:
            lines.append(head + " />")
            continue
        lines.append(head + ">")
        for k, v in sorted(l.attributes.items()):
            lines.append(f"\t\t<linkAttribute key={quoteattr(k)} value={quoteattr(v)} />")
        lines.append("\t</link>")
    lines.append("</AGMModel>")
    return "\n".join(lines) + "\n"


def world_to_json(model: WorldModel) -> str:
    return json.dumps(model.to_dict(), indent=2, sort_keys=False)


def world_from_json(text: str, source: str = "<string>") -> WorldModel:
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise WorldFileError(f"{source}:{e.lineno}:{e.colno}: malformed JSON: {e.msg}") from None
    except RecursionError:
        raise WorldFileError(f"{source}: JSON nested too deeply to be a world model") from None
    try:
        return WorldModel.from_dict(data, where=source)
    except ModelError as e:
        raise WorldFileError(str(e)) from None


def world_to_msgpack(model: WorldModel) -> bytes:
    packed: bytes = msgpack.packb(model.to_dict(), use_bin_type=True)
    return packed


def world_from_msgpack(payload: bytes, source: str = "payload") -> WorldModel:
    try:
        data = msgpack.unpackb(payload, raw=False, strict_map_key=False)
    except Exception as e:  # noqa: BLE001 - msgpack raises several unrelated types
        raise ModelError(f"{source}: not valid msgpack ({e.__class__.__name__}: {e})") from None
    return WorldModel.from_dict(data, where=source)


def load_world(path: str | os.PathLike[str]) -> WorldModel:
    """Load a world from .xml or .json (chosen by extension, XML by default)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as e:
        raise WorldFileError(f"{p}: cannot read world file: {e.strerror}") from None
    if p.suffix.lower() == ".json":
        return world_from_json(text, str(p))
    return world_from_xml(text, str(p))


def save_world(model: WorldModel, path: str | os.PathLike[str]) -> None:
    p = Path(path)
    text = world_to_json(model) if p.suffix.lower() == ".json" else world_to_xml(model)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, p)
