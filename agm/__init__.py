"""AGM: Active Grammar-based Modeling — the grammar engine.

The library core: world models, AGGL grammars, rewriting, planning,
verification and PDDL export.  It imports nothing from the services.
"""

from .aggl import GrammarError, load_grammar, load_mission, parse_grammar, parse_mission
from .grammar import ComboRule, Grammar, Mission, Pattern, Rule, TypeHierarchy
from .model import Link, ModelError, Symbol, WorldModel
from .worldio import WorldFileError, load_world, save_world

__all__ = [
    "ComboRule", "Grammar", "GrammarError", "Link", "Mission", "ModelError", "Pattern", "Rule", "Symbol",
    "TypeHierarchy", "WorldFileError", "WorldModel", "load_grammar", "load_mission", "load_world",
    "parse_grammar", "parse_mission", "save_world",
]
