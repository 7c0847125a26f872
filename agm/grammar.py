"""The grammar model: types, graph patterns, rules, combo rules and missions.

Produced by ``agm.aggl`` (the parser) and consumed by everything else.  It
holds no behaviour beyond simple derived facts (what a rule creates, deletes,
retypes), so that every backend (native search, verification, PDDL) reads the
same meaning from the same place.

Semantics of a ``*`` (negated) link: on the LHS it must be absent for the rule
to match.  On the RHS, by default, the star is ignored as the original AGM's
planner ignored it: the link is created.  The opt-in ``rhs_negated = absent``
(see ``Semantics``) reads it as "absent afterwards".  Every backend follows
``Rule.links_deleted`` / ``Rule.links_created``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

from .formula import Formula


@dataclass(frozen=True)
class Location:
    file: str
    line: int
    column: int = 0

    def __str__(self) -> str:
        return f"{self.file}:{self.line}" + (f":{self.column}" if self.column else "")


class TypeHierarchy:
    """Types with any number of parents; a node matches its type or any subtype.

    An untyped grammar (no ``types{}`` section, the pre-2017 form) accepts any
    type name, each type being only itself.
    """

    def __init__(self, parents: dict[str, tuple[str, ...]] | None = None, declared: bool = False):
        self.parents: dict[str, tuple[str, ...]] = dict(parents or {})
        self.declared = declared
        self._desc: dict[str, frozenset[str]] = {}
        self._anc: dict[str, frozenset[str]] = {}

    def add(self, name: str, parents: tuple[str, ...] = ()) -> None:
        self.parents[name] = tuple(dict.fromkeys(self.parents.get(name, ()) + parents))
        self._desc.clear()
        self._anc.clear()

    def known(self, name: str) -> bool:
        return not self.declared or name in self.parents

    def ancestors(self, name: str) -> frozenset[str]:
        """``name`` and every type it inherits from."""
        if name not in self._anc:
            out, todo = {name}, [name]
            while todo:
                for p in self.parents.get(todo.pop(), ()):
                    if p not in out:
                        out.add(p)
                        todo.append(p)
            self._anc[name] = frozenset(out)
        return self._anc[name]

    def descendants(self, name: str) -> frozenset[str]:
        """``name`` and every type that inherits from it."""
        if name not in self._desc:
            self._desc[name] = frozenset(t for t in self.parents if name in self.ancestors(t)) | {name}
        return self._desc[name]

    def is_a(self, concrete: str, pattern: str) -> bool:
        return concrete == pattern or pattern in self.ancestors(concrete)

    def names(self) -> list[str]:
        return list(self.parents)


@dataclass(frozen=True)
class Semantics:
    """Where the original AGM's meaning is not the cleanest reading, a grammar
    may opt in to another one in its header (``key = value`` lines).  The
    defaults are the original planner's meaning (docs/semantics.md).

    - ``rhs_negated``: ``create`` (default) -- a ``*`` on an RHS link is
      ignored, the link is created; ``absent`` -- the link is absent afterwards.
    - ``effect_order``: ``sequence`` (default) -- an effect's literals apply in
      the order written, so a later literal wins; ``deletes_first`` -- all
      deletions, then all additions (PDDL's reading: additions win).
    - ``effect_domain``: ``after`` (default) -- an effect's ``forall`` ranges
      over the symbols after the graph rewrite (created ones included, deleted
      ones not, with their new types); ``before`` -- over the symbols before.
    - ``dormant``: ``ignored`` (default) -- the original's planner records
      ``activates`` but never checks it (its check is commented out), so a
      dormant rule plans like any other; ``enforced`` -- a dormant rule is
      usable only once a rule naming it in ``activates`` has been applied.
    """

    rhs_negated: str = "create"
    effect_order: str = "sequence"
    effect_domain: str = "after"
    dormant: str = "ignored"

    CHOICES = {"rhs_negated": ("create", "absent"), "effect_order": ("sequence", "deletes_first"),
               "effect_domain": ("after", "before"), "dormant": ("ignored", "enforced")}

    @classmethod
    def from_properties(cls, props: dict[str, str]) -> Semantics:
        """The choices named in a grammar header; ``ValueError`` names a bad value."""
        values = {}
        for key, allowed in cls.CHOICES.items():
            if key in props:
                v = props[key].strip()
                if v not in allowed:
                    raise ValueError(f"header '{key} = {v}': expected one of {', '.join(allowed)}")
                values[key] = v
        return cls(**values)

    def non_default(self) -> dict[str, str]:
        return {k: getattr(self, k) for k, allowed in self.CHOICES.items() if getattr(self, k) != allowed[0]}


ORIGINAL = Semantics()


@dataclass(frozen=True)
class PatternNode:
    name: str
    type: str
    pos: tuple[float, float] | None = None  # editor coordinates, optional


@dataclass(frozen=True)
class PatternLink:
    src: str
    dst: str
    label: str
    negated: bool = False

    @property
    def key(self) -> tuple[str, str, str]:
        return (self.src, self.dst, self.label)


@dataclass
class Pattern:
    """A graph pattern: typed variable nodes and (possibly negated) links."""

    nodes: dict[str, PatternNode] = field(default_factory=dict)
    links: list[PatternLink] = field(default_factory=list)
    # (how many links there were, the positive ones, the negated ones): read often by
    # matching and grounding; links are only ever appended, so their count tells it is current.
    _split: tuple[int, list[PatternLink], list[PatternLink]] | None = field(
        default=None, init=False, repr=False, compare=False)

    def _links_split(self) -> tuple[int, list[PatternLink], list[PatternLink]]:
        s = self._split
        if s is None or s[0] != len(self.links):
            s = self._split = (len(self.links), [l for l in self.links if not l.negated],
                               [l for l in self.links if l.negated])
        return s

    @property
    def positive(self) -> list[PatternLink]:
        """The links the pattern needs (a shared list: do not change it)."""
        return self._links_split()[1]

    @property
    def negative(self) -> list[PatternLink]:
        """The links the pattern forbids (a shared list: do not change it)."""
        return self._links_split()[2]


@dataclass
class Rule:
    name: str
    lhs: Pattern
    rhs: Pattern
    active: bool = True
    cost: float = 1.0
    success: float = 1.0  # probability the action achieves its RHS
    hierarchical: bool = False
    dormant: bool = False  # usable only once activated by a rule's ``activates``
    activates: tuple[str, ...] = ()
    precondition: Formula | None = None
    effect: Formula | None = None
    location: Location | None = None
    semantics: Semantics = ORIGINAL

    @property
    def plan_cost(self) -> float:
        """Expected cost: an action that succeeds with probability p is retried 1/p times."""
        return self.cost / self.success

    @property
    def needs_activation(self) -> bool:
        """Dormant, and the grammar enforces dormancy (``Semantics.dormant``)."""
        return self.dormant and self.semantics.dormant == "enforced"

    # Derived facts, shared by every backend.
    @cached_property
    def kept(self) -> list[str]:
        return [n for n in self.lhs.nodes if n in self.rhs.nodes]

    @cached_property
    def created(self) -> list[str]:
        return [n for n in self.rhs.nodes if n not in self.lhs.nodes]

    @cached_property
    def deleted(self) -> list[str]:
        return [n for n in self.lhs.nodes if n not in self.rhs.nodes]

    @cached_property
    def retyped(self) -> dict[str, str]:
        return {n: self.rhs.nodes[n].type for n in self.kept
                if self.rhs.nodes[n].type != self.lhs.nodes[n].type}

    @cached_property
    def links_deleted(self) -> list[tuple[str, str, str]]:
        """Links the rewrite removes, applied before ``links_created``.

        As the original: every LHS link (star included) that the RHS does not
        repeat exactly is removed (a starred one was absent anyway), except
        links of deleted nodes, which go with them.  With ``rhs_negated =
        absent``, RHS-only starred links are removed too."""
        gone = set(self.deleted)
        rhs = {(l.key, l.negated) for l in self.rhs.links}
        out = list(dict.fromkeys(
            l.key for l in self.lhs.links
            if not l.negated and (l.key, l.negated) not in rhs and l.src not in gone and l.dst not in gone))
        if self.semantics.rhs_negated == "absent":
            lhs_keys = {l.key for l in self.lhs.links}
            out += [l.key for l in self.rhs.negative if l.key not in lhs_keys and l.key not in out]
        return out

    @cached_property
    def links_created(self) -> list[tuple[str, str, str]]:
        """Links the rewrite adds.  As the original: every RHS link the LHS
        does not have exactly, a starred one included (its star is ignored);
        with ``rhs_negated = absent`` starred RHS links are never created."""
        lhs = {(l.key, l.negated) for l in self.lhs.links}
        absent = self.semantics.rhs_negated == "absent"
        return list(dict.fromkeys(l.key for l in self.rhs.links
                                  if (l.key, l.negated) not in lhs and not (absent and l.negated)))

    @cached_property
    def links_after(self) -> list[tuple[str, str, str]]:
        """Links certainly present after the rewrite (before the effect): kept
        positive links and created ones."""
        deleted = set(self.links_deleted)
        kept = [l.key for l in self.lhs.positive if l.key not in deleted
                and l.src not in self.deleted and l.dst not in self.deleted]
        return list(dict.fromkeys(kept + self.links_created))

    @cached_property
    def creation_context(self) -> dict[str, tuple[str, ...]]:
        """For each created node, the LHS nodes the RHS links it to: where it came from."""
        lhs = sorted(self.lhs.nodes)
        return {n: tuple(u for u in lhs if any({l.src, l.dst} == {n, u} for l in self.rhs.positive))
                for n in self.created}

    @property
    def variables(self) -> list[str]:
        return list(dict.fromkeys([*self.lhs.nodes, *self.rhs.nodes]))


@dataclass(frozen=True)
class ComboPart:
    rule: str
    alias: str
    optional: bool = False


@dataclass
class ComboRule:
    """A rule made of other rules applied in sequence (``RULE as ALIAS``).

    ``where`` holds equivalence classes of ``alias.variable`` references that
    must be bound to the same symbol.
    """

    name: str
    parts: list[ComboPart]
    where: list[list[tuple[str, str]]]
    active: bool = True
    cost: float = 1.0
    success: float = 1.0
    hierarchical: bool = False
    dormant: bool = False
    activates: tuple[str, ...] = ()
    location: Location | None = None
    semantics: Semantics = ORIGINAL

    @property
    def plan_cost(self) -> float:
        return self.cost / self.success

    @property
    def needs_activation(self) -> bool:
        return self.dormant and self.semantics.dormant == "enforced"


@dataclass
class Grammar:
    name: str
    types: TypeHierarchy
    rules: dict[str, Rule | ComboRule]
    properties: dict[str, str] = field(default_factory=dict)
    source: str = "<string>"
    warnings: list[str] = field(default_factory=list)
    semantics: Semantics = ORIGINAL

    @property
    def plain_rules(self) -> list[Rule]:
        return [r for r in self.rules.values() if isinstance(r, Rule)]

    @property
    def active_rules(self) -> list[Rule | ComboRule]:
        return [r for r in self.rules.values() if r.active]

    def used_types(self) -> set[str]:
        out: set[str] = set()
        for r in self.plain_rules:
            for p in (r.lhs, r.rhs):
                out.update(n.type for n in p.nodes.values())
        return out


@dataclass
class Mission:
    """A goal: a graph pattern whose numeric node ids are constants (existing
    symbols) and other ids variables, with an optional precondition formula."""

    pattern: Pattern
    precondition: Formula | None = None
    source: str = "<string>"

    @property
    def constants(self) -> dict[str, int]:
        return {n: int(n) for n in self.pattern.nodes if is_int(n)}

    @property
    def variables(self) -> list[str]:
        return [n for n in self.pattern.nodes if not is_int(n)]


def is_int(s: str) -> bool:
    """Is ``s`` an integer literal (a symbol id, in missions and formulas)?"""
    try:
        int(s)
        return True
    except ValueError:
        return False
