"""The task's vocabulary: predicates, action names and objects.

* **Symbols** are PDDL objects: world symbol ``N`` is ``sN`` (world symbols
  of types no pattern reads are left out); symbols created during planning
  come from per-rule pools of spare objects (``agm.pddl.pool``).
* **Types** are predicates, not PDDL types, because rules retype symbols:
  ``(is-T ?x)`` holds when ``T`` is the symbol's concrete type or one of its
  ancestors, so a rule node of type ``T`` (precondition ``(is-T ?x)``) matches
  ``T`` and every subtype.  Only types some pattern, quantifier or mission
  reads get a predicate.
* **Links** are binary predicates ``(link-LABEL ?src ?dst)``; the prefixes keep
  labels, types and internal predicates apart.  Names are lower-cased (PDDL is
  case-insensitive) and sanitised, clashes get a ``_2`` suffix.
* ``(alive ?x)``: see ``alive`` below.
"""

from __future__ import annotations

import re

from .. import formula as F
from ..grammar import ComboRule, Rule, is_int
from . import pool
from .errors import UnsupportedFeature
from .names import Names
from .select import Selection


class Vocabulary:
    def __init__(self, sel: Selection):
        self.th = sel.types
        pattern_types, labels, consts = _read(sel)
        for c in consts:
            if c not in sel.start.types:
                raise UnsupportedFeature(f"a formula refers to symbol {c}, which is not in the world")
        self.pattern_types = pattern_types
        self.labels = labels
        self.alive = _alive_constants(sel)
        # Two namespaces; the combos name their own predicates and actions in them later.
        self.predicate_names = Names()
        self.type_pred = {t: self.predicate_names.get(("T", t), t, "is-") for t in sorted(pattern_types)}
        self.link_pred = {l: self.predicate_names.get(("L", l), l, "link-") for l in sorted(labels)}
        self.action_names = Names(reserved={"achieve-mission"})
        planning: list[Rule | ComboRule] = [*sel.rules, *sel.combos]
        self.action_name = {r.name: self.action_names.get(("R", r.name), r.name) for r in planning}
        self.activated_pred = {n: self.predicate_names.get(("A", n), n, "activated-") for n in sorted(sel.dormant)}
        self.pools = pool.name_pools(sel.plain, self.predicate_names)

    # -- which type predicates a symbol carries -------------------------------------
    def types_of(self, pattern_type: str) -> set[str]:
        """Type predicates a symbol matching ``pattern_type`` may carry."""
        out: set[str] = set()
        for t in self.th.descendants(pattern_type):
            out |= self.th.ancestors(t)
        return out & self.pattern_types

    def surely_of(self, pattern_type: str) -> frozenset[str]:
        """Type predicates every symbol matching ``pattern_type`` carries."""
        out: frozenset[str] | None = None
        for t in self.th.descendants(pattern_type):
            out = self.preds_of(t) if out is None else out & self.preds_of(t)
        return out or frozenset()

    def preds_of(self, concrete: str) -> frozenset[str]:
        """Type predicates true for a symbol of concrete type ``concrete``."""
        return self.th.ancestors(concrete) & self.pattern_types

    def overlap(self, a: str, b: str) -> bool:
        """Whether nodes of types ``a`` and ``b`` can match one symbol."""
        return bool(self.th.descendants(a) & self.th.descendants(b))


def obj(sid: int) -> str:
    """The PDDL object of world symbol ``sid``."""
    return f"s{sid}" if sid >= 0 else f"sn{-sid}"


def natural(name: str) -> tuple[str, int]:
    """Sort key: ``s2`` before ``s10``."""
    m = re.match(r"([a-z]+)(\d+)$", name)
    return (m.group(1), int(m.group(2))) if m else (name, 0)


def world_objects(sel: Selection, vocab: Vocabulary, constants: set[int]) -> dict[str, int]:
    """World symbols that can matter: they carry a type predicate or are
    named by a formula or the mission (``constants``)."""
    objects: dict[str, int] = {}
    for sid, typ in sorted(sel.start.types.items()):
        if vocab.preds_of(typ) or sid in constants:
            objects[obj(sid)] = sid
    for sid in constants:
        objects.setdefault(obj(sid), sid)
    return objects


def _read(sel: Selection) -> tuple[set[str], set[str], set[int]]:
    """Types, link labels and constants the patterns and formulas read."""
    types: set[str] = set()
    labels: set[str] = set()
    consts: set[int] = set()
    formulas: list[F.Formula] = []
    for r in sel.plain:
        types.update(n.type for n in r.lhs.nodes.values())
        for p in (r.lhs, r.rhs):
            labels.update(l.label for l in p.links)
        formulas += [f for f in (r.precondition, r.effect) if f is not None]
    m = sel.mission
    types.update(n.type for n in m.pattern.nodes.values())
    labels.update(l.label for l in m.pattern.links)
    if m.precondition is not None:
        formulas.append(m.precondition)
    for f in formulas:
        types.update(F.quantified_types(f).values())
        labels.update(a.label for a, _ in F.link_atoms(f))
        consts.update(int(t) for t in F.free_terms(f) if is_int(t))
    return types, labels, consts


def _alive_constants(sel: Selection) -> set[int]:
    """Constants an effect{} adds links to, when some rule deletes symbols: the
    engine drops such an atom once the symbol is gone, so these get an
    ``(alive ?x)`` fact that deletion removes."""
    out: set[int] = set()
    if not any(r.deleted for r in sel.plain):
        return out
    for r in sel.plain:
        if r.effect is None:
            continue
        for a, positive in F.link_atoms(r.effect):
            if positive:
                out |= {int(t) for t in (a.src, a.dst) if is_int(t) and t not in r.variables}
    return out
