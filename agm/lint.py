"""``agm check``: findings about a grammar that loads but may not do what its
author meant.  Each finding has a kind, the rule or type, and a message.

- ``unknown-type``: a world symbol whose type the grammar does not know
  (undeclared types in rules are load errors in typed grammars);
- ``never-fires``: a dormant rule no rule activates, or (given a world) a rule
  whose LHS is unreachable from that world even ignoring deletions;
- ``no-effect``: a rule whose RHS equals its LHS and has no effect block;
- ``unused-type``: a declared type no rule mentions;
- ``never-created``: a link label that a precondition, an effect condition
  or the mission tests (LHS links: ``never-fires``), but that no rule, effect or (given)
  world ever creates -- how ``(eq a b)`` misread as a link would have shown;
- ``semantics``: a rule whose meaning depends on a reading the grammar header
  may choose (``agm.grammar.Semantics``): a starred RHS link, a dormant rule, an effect that
  adds a link and later deletes one with the same label, an effect ``forall``
  whose domain the rule's creations or retypes change.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from . import formula as F
from .grammar import Grammar, Mission, Pattern, Rule
from .heuristic import RelaxedHeuristic
from .model import WorldModel
from .state import State


@dataclass
class Finding:
    kind: str
    subject: str
    message: str

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "subject": self.subject, "message": self.message}


def check(grammar: Grammar, world: WorldModel | None = None, mission: Mission | None = None) -> list[Finding]:
    out: list[Finding] = []
    th = grammar.types
    used = grammar.used_types()
    if th.declared:
        mentioned = set(used)
        for t in list(used):
            mentioned |= th.ancestors(t)
        for t in th.names():
            if t not in mentioned:
                out.append(Finding("unused-type", t, f"type '{t}' is declared but no rule uses it"))
    activated = {a for r in grammar.rules.values() for a in r.activates}
    for r in grammar.rules.values():
        if r.needs_activation and r.name not in activated:
            out.append(Finding("never-fires", r.name, f"rule '{r.name}' is dormant and no rule activates it"))
    for r in grammar.plain_rules:
        same_nodes = {n: p.type for n, p in r.lhs.nodes.items()} == {n: p.type for n, p in r.rhs.nodes.items()}
        if same_nodes and {l.key for l in r.lhs.positive} == {l.key for l in r.rhs.positive} \
                and not r.rhs.negative and r.effect is None:
            out.append(Finding("no-effect", r.name, f"rule '{r.name}' changes nothing (its RHS equals its LHS)"))
    if world is not None:
        known = set(th.names()) | used
        for t in sorted({s.type for s in world.symbols.values()} - known):
            if th.declared or not any(th.is_a(t, u) for u in used):
                out.append(Finding("unknown-type", t, f"the world has symbols of type '{t}', "
                                                      f"which no rule of the grammar mentions"))
    out += _unreachable(grammar, world)
    out += _never_created(grammar, world, mission)
    for r in grammar.plain_rules:
        out += _semantic_choices(grammar, r)
    return out


def _tested_labels(f: F.Formula | None) -> set[str]:
    return set() if f is None else {a.label for a, _ in F.link_atoms(f)}


def _never_created(grammar: Grammar, world: WorldModel | None, mission: Mission | None) -> list[Finding]:
    created: set[str] = set()
    tested: dict[str, str] = {}  # label -> where it is first tested
    for r in grammar.plain_rules:
        created |= {l for _, _, l in r.links_created}
        if r.effect is not None:
            created |= {a.label for a, pos in _literals(r.effect) if pos}
            conds = [w.cond for w in _whens(r.effect)]
            for c in conds:
                for lb in _tested_labels(c):
                    tested.setdefault(lb, f"an effect condition of rule '{r.name}'")
        for lb in _tested_labels(r.precondition):
            tested.setdefault(lb, f"the precondition of rule '{r.name}'")
    if mission is not None:
        for l in mission.pattern.links:
            tested.setdefault(l.label, f"the mission {mission.source}")
        for lb in _tested_labels(mission.precondition):
            tested.setdefault(lb, f"the mission's precondition {mission.source}")
    if world is not None:
        created |= {k[2] for k in world.links}
    out = []
    for lb, where in sorted(tested.items()):
        if lb not in created:
            tail = "or the world" if world is not None else "(and, unless the world has it, it is never true)"
            out.append(Finding("never-created", lb, f"link label '{lb}' is tested in {where}, but no rule, "
                                                    f"effect {tail} creates it"))
    return out


def _whens(f: F.Formula) -> Iterator[F.When]:
    if isinstance(f, F.When):
        yield f
        yield from _whens(f.effect)
    elif isinstance(f, (F.And, F.Or)):
        for a in f.args:
            yield from _whens(a)
    elif isinstance(f, (F.Forall, F.Exists)):
        yield from _whens(f.body)
    elif isinstance(f, F.Not):
        yield from _whens(f.arg)


def _literals(f: F.Formula, pos: bool = True) -> Iterator[tuple[F.LinkAtom, bool]]:
    """An effect's link literals in the order written (conditions left out)."""
    if isinstance(f, F.LinkAtom):
        yield f, pos
    elif isinstance(f, F.Not):
        yield from _literals(f.arg, not pos)
    elif isinstance(f, F.And):
        for a in f.args:
            yield from _literals(a, pos)
    elif isinstance(f, F.Forall):
        yield from _literals(f.body, pos)
    elif isinstance(f, F.When):
        yield from _literals(f.effect, pos)


def _semantic_choices(grammar: Grammar, r: Rule) -> list[Finding]:
    """Where this rule means something else under another ``Semantics`` reading."""
    out = []
    sem = r.semantics
    lhs = {(l.key, l.negated) for l in r.lhs.links}
    starred = [l for l in r.rhs.negative if (l.key, True) not in lhs]
    if starred:
        now = "creates it (as the original)" if sem.rhs_negated == "create" else "makes it absent"
        out.append(Finding("semantics", r.name, f"rule '{r.name}' stars RHS link "
                           f"{starred[0].src}->{starred[0].dst}({starred[0].label}): this grammar {now}; "
                           f"header 'rhs_negated = create|absent' chooses"))
    if r.dormant:
        now = "enforces it" if sem.dormant == "enforced" else "plans it like any rule (as the original)"
        out.append(Finding("semantics", r.name, f"rule '{r.name}' is dormant: this grammar {now}; "
                           f"header 'dormant = ignored|enforced' chooses"))
    if r.effect is None:
        return out
    qvars = set(F.quantified_types(r.effect))
    # Two atoms may name the same link unless a position holds two different
    # rule variables (an LHS match is injective) or two different ids.
    def may_meet(x: F.LinkAtom, y: F.LinkAtom) -> bool:
        return all(s == t or s in qvars or t in qvars for s, t in ((x.src, y.src), (x.dst, y.dst)))
    added: list[F.LinkAtom] = []
    for a, pos in _literals(r.effect):
        if pos:
            added.append(a)
        elif any(b.label == a.label and may_meet(a, b) for b in added):
            out.append(Finding("semantics", r.name, f"rule '{r.name}': its effect adds a '{a.label}' link and "
                               f"later deletes one: applied in order ({sem.effect_order} here) the deletion wins; "
                               f"header 'effect_order = sequence|deletes_first' chooses"))
            break
    th = grammar.types
    changed = [r.rhs.nodes[n].type for n in r.created] + \
              [t for n, new in r.retyped.items() for t in (r.lhs.nodes[n].type, new)]
    for v, qt in F.quantified_types(r.effect).items():
        if any(th.is_a(t, qt) for t in changed):
            out.append(Finding("semantics", r.name, f"rule '{r.name}': its effect's forall {v}:{qt} ranges over "
                               f"symbols the rule creates or retypes ({sem.effect_domain} the rewrite here); "
                               f"header 'effect_domain = after|before' chooses"))
            break
    return out


def _unreachable(grammar: Grammar, world: WorldModel | None) -> list[Finding]:
    """Rules whose LHS is unreachable from ``world`` even ignoring deletions."""
    if world is None:
        return []
    start = State.from_model(world)
    findings = []
    for r in grammar.plain_rules:
        probe = Mission(Pattern(dict(r.lhs.nodes), list(r.lhs.positive)))
        h = RelaxedHeuristic(grammar, probe, start, active_only=False)
        if h(start)[0] == float("inf"):
            need = ", ".join(sorted({p.type for p in r.lhs.nodes.values()}))
            findings.append(Finding("never-fires", r.name,
                                    f"rule '{r.name}' can never match from this world "
                                    f"(its left-hand side needs {need} and their links)"))
    return findings
