"""``agm check``: findings about a grammar that loads but may not do what its
author meant.  Each finding has a kind, the rule or type, and a message.

- ``unknown-type``: a world symbol whose type the grammar does not know
  (undeclared types in rules are load errors in typed grammars);
- ``never-fires``: a dormant rule no rule activates, or (given a world) a rule
  whose LHS is unreachable from that world even ignoring deletions;
- ``no-effect``: a rule whose RHS equals its LHS and has no effect block;
- ``unused-type``: a declared type no rule mentions.
"""

from __future__ import annotations

from dataclasses import dataclass

from .grammar import Grammar, Mission, Pattern
from .heuristic import RelaxedHeuristic
from .model import WorldModel
from .state import State


@dataclass
class Finding:
    kind: str
    subject: str
    message: str

    def to_dict(self) -> dict:
        return {"kind": self.kind, "subject": self.subject, "message": self.message}


def check(grammar: Grammar, world: WorldModel | None = None) -> list[Finding]:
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
        if r.dormant and r.name not in activated:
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
