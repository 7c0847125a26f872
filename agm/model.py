"""The world model: typed, attributed symbols and directed labeled links.

This is the one data structure the rest of the system passes around: agents
propose new versions of it, the executive verifies and broadcasts it, the
planner searches over its structure.  Several links may join two symbols as
long as their labels differ, so a link is identified by (src, dst, label).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from operator import itemgetter
from typing import Any

LinkKey = tuple[int, int, str]  # (src, dst, label)

# Symbol ids and model versions stay below 2**62, so that every id a plan creates
# (counting up from the largest) and every later version still fits the wire's
# 64-bit integers.
MAX_ID = 2**62 - 1

# Geometric links: the original AGM keeps poses as "RT" links; symbols reachable
# only through them are geometry, not knowledge, and are left out of planning.
GEOMETRIC_LABELS = frozenset({"RT"})


class ModelError(ValueError):
    """A world model is inconsistent (dangling link, duplicate id, ...)."""


@dataclass
class Symbol:
    id: int
    type: str
    attributes: dict[str, str] = field(default_factory=dict)


@dataclass
class Link:
    src: int
    dst: int
    label: str
    attributes: dict[str, str] = field(default_factory=dict)

    @property
    def key(self) -> LinkKey:
        return (self.src, self.dst, self.label)


class WorldModel:
    """A versioned graph of symbols and links."""

    def __init__(self, version: int = 0):
        self.version = version
        self.symbols: dict[int, Symbol] = {}
        self.links: dict[LinkKey, Link] = {}

    # -- construction -------------------------------------------------------
    def add_symbol(self, id: int, type: str, attributes: dict[str, str] | None = None) -> Symbol:
        if not isinstance(id, int) or isinstance(id, bool):
            raise ModelError(f"symbol id must be an integer, got {id!r}")
        if not 0 <= id <= MAX_ID:
            raise ModelError(f"symbol id {id} is out of range (0 .. 2**62 - 1)")
        if id in self.symbols:
            raise ModelError(f"duplicate symbol id {id}")
        if not type:
            raise ModelError(f"symbol {id} has no type")
        sym = Symbol(id, type, dict(attributes or {}))
        self.symbols[id] = sym
        return sym

    def add_link(self, src: int, dst: int, label: str, attributes: dict[str, str] | None = None) -> Link:
        for end in (src, dst):
            if end not in self.symbols:
                raise ModelError(f"link {src}->{dst}({label}) refers to missing symbol {end}")
        if not label:
            raise ModelError(f"link {src}->{dst} has no label")
        key = (src, dst, label)
        if key in self.links:
            raise ModelError(f"duplicate link {src}->{dst}({label})")
        link = Link(src, dst, label, dict(attributes or {}))
        self.links[key] = link
        return link

    def merge_attributes(self, symbols: Mapping[int, Mapping[str, str]],
                         links: Mapping[LinkKey, Mapping[str, str]]) -> None:
        """Merge attributes into existing symbols and links, in place; all or
        nothing: a symbol or link the model lacks raises ModelError naming it
        before anything changes.  The one attribute merge (attribute updates
        on the wire, deltas in the executive's journal)."""
        for sid in symbols:
            if sid not in self.symbols:
                raise ModelError(f"no symbol {sid} in model v{self.version}")
        for key in links:
            if key not in self.links:
                raise ModelError(f"no link {key[0]}->{key[1]}({key[2]}) in model v{self.version}")
        for sid, attrs in symbols.items():
            self.symbols[sid].attributes.update(attrs)
        for key, attrs in links.items():
            self.links[key].attributes.update(attrs)

    def remove_symbol(self, id: int) -> None:
        del self.symbols[id]
        for key in [k for k in self.links if k[0] == id or k[1] == id]:
            del self.links[key]

    def remove_link(self, src: int, dst: int, label: str) -> None:
        del self.links[(src, dst, label)]

    # -- queries ------------------------------------------------------------
    def __contains__(self, id: int) -> bool:
        return id in self.symbols

    def __len__(self) -> int:
        return len(self.symbols)

    def next_id(self) -> int:
        return max(self.symbols, default=0) + 1

    def links_of(self, id: int) -> Iterator[Link]:
        return (l for l in self.links.values() if l.src == id or l.dst == id)

    def structure(self) -> tuple[dict[int, str], frozenset[LinkKey]]:
        """Types and link keys: what the grammar governs (attributes excluded)."""
        return {s.id: s.type for s in self.symbols.values()}, frozenset(self.links)

    def same_structure(self, other: WorldModel) -> bool:
        return self.structure() == other.structure()

    def planning_view(self) -> WorldModel:
        """The model without geometric links and the symbols only they reach."""
        return without_geometry(self)

    def copy(self) -> WorldModel:
        m = WorldModel(self.version)
        for s in self.symbols.values():
            m.symbols[s.id] = Symbol(s.id, s.type, dict(s.attributes))
        for k, l in self.links.items():
            m.links[k] = Link(l.src, l.dst, l.label, dict(l.attributes))
        return m

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, WorldModel):
            return NotImplemented
        return (self.version == other.version and self.symbols == other.symbols
                and self.links == other.links)

    def __repr__(self) -> str:
        return f"WorldModel(v{self.version}, {len(self.symbols)} symbols, {len(self.links)} links)"

    # -- plain-data form (JSON, msgpack) -------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "version": self.version,
            "symbols": [{"id": s.id, "type": s.type, "attributes": dict(s.attributes)}
                        for s in sorted(self.symbols.values(), key=lambda s: s.id)],
            "links": [{"src": l.src, "dst": l.dst, "label": l.label, "attributes": dict(l.attributes)}
                      for l in sorted(self.links.values(), key=lambda l: l.key)],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "model") -> WorldModel:
        """Build a model from its plain-data form, naming the bad part on error."""
        if not isinstance(data, dict):
            raise ModelError(f"{where}: expected a mapping, got {type(data).__name__}")
        version = data.get("version", 0)
        if not isinstance(version, int) or isinstance(version, bool):
            raise ModelError(f"{where}.version: expected an integer, got {version!r}")
        if not 0 <= version <= MAX_ID:
            raise ModelError(f"{where}.version: {version} is out of range (0 .. 2**62 - 1)")
        m = cls(version)
        symbols = data.get("symbols", [])
        links = data.get("links", [])
        for name, value in (("symbols", symbols), ("links", links)):
            if not isinstance(value, list):
                raise ModelError(f"{where}.{name}: expected a list, got {type(value).__name__}")
        for i, s in enumerate(symbols):
            at = f"{where}.symbols[{i}]"
            if not isinstance(s, dict):
                raise ModelError(f"{at}: expected a mapping")
            _check_fields(s, at, ("id", int), ("type", str))
            try:
                m.add_symbol(s["id"], s["type"], _attrs(s.get("attributes"), at))
            except ModelError as e:
                raise ModelError(f"{at}: {e}") from None
        for i, l in enumerate(links):
            at = f"{where}.links[{i}]"
            if not isinstance(l, dict):
                raise ModelError(f"{at}: expected a mapping")
            _check_fields(l, at, ("src", int), ("dst", int), ("label", str))
            try:
                m.add_link(l["src"], l["dst"], l["label"], _attrs(l.get("attributes"), at))
            except ModelError as e:
                raise ModelError(f"{at}: {e}") from None
        return m


def _check_fields(d: dict[str, Any], at: str, *specs: tuple[str, type]) -> None:
    for name, kind in specs:
        if name not in d:
            raise ModelError(f"{at}: missing '{name}'")
        v = d[name]
        if not isinstance(v, kind) or (kind is int and isinstance(v, bool)):
            raise ModelError(f"{at}.{name}: expected {kind.__name__}, got {v!r}")


def _attrs(value: object, at: str) -> dict[str, str]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ModelError(f"{at}.attributes: expected a mapping")
    out = {}
    for k, v in value.items():
        if not isinstance(k, str):
            raise ModelError(f"{at}.attributes: key {k!r} is not a string")
        if not isinstance(v, str):  # attributes are strings, as in the original AGM
            raise ModelError(f"{at}.attributes.{k}: expected a string, got {type(v).__name__} {v!r}")
        out[k] = v
    return out


def rebase_attributes(proposed: WorldModel, base: WorldModel, current: WorldModel) -> WorldModel:
    """``proposed`` (built on ``base``) with the attribute changes ``current`` made since
    ``base`` kept: a three-way merge per attribute of every symbol and link the three
    share.  Where the proposal left an attribute as it was in ``base``, ``current``'s value
    wins (an attribute update the proposer had not seen, a pose say); where the proposal
    changed it, the proposal's value wins.  Structure is the proposal's."""
    out = proposed.copy()

    def merge(p: dict[str, str], b: dict[str, str], c: dict[str, str]) -> None:
        for k in c.keys() | b.keys():
            if p.get(k) == b.get(k) and k in c:
                p[k] = c[k]

    for sid, s in out.symbols.items():
        if sid in base.symbols and sid in current.symbols:
            merge(s.attributes, base.symbols[sid].attributes, current.symbols[sid].attributes)
    for key, link in out.links.items():
        if key in base.links and key in current.links:
            merge(link.attributes, base.links[key].attributes, current.links[key].attributes)
    return out


def rebase(proposed: WorldModel, base: WorldModel, current: WorldModel) -> WorldModel | None:
    """What ``proposed`` changed since ``base``, made on ``current`` instead (a three-way
    merge), or None when the two overlap: when the proposal and ``current`` both touched
    one symbol since ``base`` (added, removed or retyped it, or added or removed one of
    its links), even alike.  Attributes merge one by one: those the proposal changed take
    its value, the rest keep ``current``'s (an update the proposer had not seen).  The
    result has ``current``'s version."""
    def touched(m: WorldModel) -> tuple[set[int], set[LinkKey], set[int]]:
        syms = {i for i in base.symbols.keys() | m.symbols.keys()
                if (s := base.symbols.get(i)) is None or (t := m.symbols.get(i)) is None or s.type != t.type}
        links = base.links.keys() ^ m.links.keys()
        return syms, links, syms | {e for k in links for e in k[:2]}

    p_syms, p_links, p_all = touched(proposed)
    if p_all & touched(current)[2]:
        return None
    out = current.copy()
    for i in p_syms:                     # added, removed or retyped by the proposal
        if i not in proposed.symbols:
            del out.symbols[i]           # its links are in p_links: the proposal dropped them too
        elif i in out.symbols:
            out.symbols[i].type = proposed.symbols[i].type
        else:
            out.symbols[i] = Symbol(i, proposed.symbols[i].type, dict(proposed.symbols[i].attributes))
    for k in p_links:
        if k in proposed.links:
            out.links[k] = Link(*k, dict(proposed.links[k].attributes))
        else:
            del out.links[k]

    def push(o: dict[str, str], b: dict[str, str], p: dict[str, str]) -> None:
        for k in b.keys() | p.keys():
            if b.get(k) != p.get(k):     # the proposal changed it: its value (or its removal) wins
                if k in p:
                    o[k] = p[k]
                else:
                    o.pop(k, None)

    for i, sym in proposed.symbols.items():
        if i in base.symbols:
            push(out.symbols[i].attributes, base.symbols[i].attributes, sym.attributes)
    for k, link in proposed.links.items():
        if k in base.links:
            push(out.links[k].attributes, base.links[k].attributes, link.attributes)
    return out


def without_geometry(model: WorldModel) -> WorldModel:
    """Drop geometric (RT) links and the symbols reachable only through them.

    A symbol is kept if it is reachable from some symbol that has a
    non-geometric link, or if it has no geometric link at all.
    """
    if GEOMETRIC_LABELS.isdisjoint(map(itemgetter(2), model.links)):   # (C speed: this runs per verification)
        return model
    geo = [l for l in model.links.values() if l.label in GEOMETRIC_LABELS]
    touched_by_knowledge = {e for k in model.links if k[2] not in GEOMETRIC_LABELS for e in k[:2]}
    touched_by_geometry = {e for l in geo for e in (l.src, l.dst)}
    keep = {i for i in model.symbols if i in touched_by_knowledge or i not in touched_by_geometry}
    out = WorldModel(model.version)
    for i in sorted(keep):
        s = model.symbols[i]
        out.symbols[i] = Symbol(i, s.type, dict(s.attributes))
    for k, l in model.links.items():
        if l.label not in GEOMETRIC_LABELS and l.src in keep and l.dst in keep:
            out.links[k] = Link(l.src, l.dst, l.label, dict(l.attributes))
    return out


def model_from_structure(types: dict[int, str], links: Iterable[LinkKey], version: int = 0) -> WorldModel:
    m = WorldModel(version)
    for i, t in types.items():
        m.add_symbol(i, t)
    for s, d, l in links:
        m.add_link(s, d, l)
    return m
