"""Loading a grammar, a world and a mission together, reconciling them.

Real files disagree in small ways the original tolerated; each fix here is
reported as a warning, never silent:

- a world or mission type that differs from a grammar type only in letter
  case (``LCTN`` vs ``lctn``) takes the grammar's spelling;
- a mission constant (numeric id) missing from the world, or whose type no
  sequence of rules can make the mission's, is an error (``agm.mission.Goal``);
- in a typed grammar, a world symbol of a type the grammar does not declare is
  an error naming the symbol (it could never match, and would make a mission
  look unsolvable).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from .aggl import load_grammar, load_mission
from .grammar import Grammar, Mission, PatternNode
from .mission import check_constants
from .model import ModelError, WorldModel
from .worldio import load_world


@dataclass
class Problem:
    grammar: Grammar
    world: WorldModel
    mission: Mission | None
    warnings: list[str] = field(default_factory=list)


def grammar_type_names(g: Grammar) -> set[str]:
    return set(g.types.names()) | g.used_types()


def align_types(g: Grammar, world: WorldModel, mission: Mission | None, where: str = "world") -> list[str]:
    """Respell types that match a grammar type only up to letter case (in place)."""
    known = grammar_type_names(g)
    by_lower: dict[str, str] = {}
    for t in known:
        by_lower.setdefault(t.lower(), t)
    warnings: list[str] = []
    renamed: dict[str, str] = {}
    for s in world.symbols.values():
        if s.type not in known and s.type.lower() in by_lower:
            renamed[s.type] = by_lower[s.type.lower()]
            s.type = by_lower[s.type.lower()]
    for old, new in sorted(renamed.items()):
        warnings.append(f"{where}: type '{old}' read as the grammar's '{new}' (letter case differs)")
    if mission is not None:
        p = mission.pattern
        mrenamed = {}
        for name, n in list(p.nodes.items()):
            if n.type not in known and n.type.lower() in by_lower:
                mrenamed[n.type] = by_lower[n.type.lower()]
                p.nodes[name] = PatternNode(n.name, by_lower[n.type.lower()], n.pos)
        for old, new in sorted(mrenamed.items()):
            warnings.append(f"{mission.source}: type '{old}' read as the grammar's '{new}' (letter case differs)")
    return warnings


def check_world_types(g: Grammar, world: WorldModel, where: str = "world") -> None:
    """A typed grammar's world may only use declared types (after ``align_types``)."""
    if not g.types.declared:
        return
    bad = sorted((i, s.type) for i, s in world.planning_view().symbols.items() if not g.types.known(s.type))
    if bad:
        listed = ", ".join(f"symbol {i} ('{t}')" for i, t in bad[:5]) + (" ..." if len(bad) > 5 else "")
        raise ModelError(f"{where}: {listed}: type not declared in the grammar {g.source}")


def load_problem(grammar_path: str | os.PathLike[str], world_path: str | os.PathLike[str],
                 mission_path: str | os.PathLike[str] | None = None,
                 search_path: list[str] | None = None) -> Problem:
    g = load_grammar(grammar_path, search_path)
    w = load_world(world_path)
    m = load_mission(mission_path) if mission_path else None
    warnings = list(g.warnings)
    warnings += align_types(g, w, m, where=str(world_path))
    check_world_types(g, w, str(world_path))
    if m is not None:
        check_constants(w, m)
    return Problem(g, w, m, warnings)
