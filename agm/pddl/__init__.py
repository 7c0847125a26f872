"""Compile a grammar, a world and a mission to PDDL (domain + problem).

The export is the baseline the native planner is judged against, so it is
meant to be the encoding a PDDL expert would write, and it follows exactly the
rewriting semantics of ``agm.rewrite`` (one action per plan step, the same
costs, the same symbol ids once mapped back by ``agm.fastdownward``).

The compiler runs in phases, in the manner of Fast Downward's translator; each
module's docstring gives its part of the encoding:

* ``select``: which rules plan (active ones, dormant ones only once
  activated); ``relaxed``: the relaxed analysis that tells whether the mission
  is reachable and sizes the default object pool (``estimate_pool``).
* ``vocabulary``: predicates (types, links, activation, ``alive``), action
  names, objects.
* Actions as data (``actions``), built from typed conditions
  (``conditions``): ``rules`` (a rule's match and rewrite), ``formulas``
  (preconditions), ``effects`` (``effect{}``), ``combos`` (locked sequences),
  ``goal`` (the mission), ``costs``.
* ``pool``: the spare objects for created symbols, per creating rule.
* ``writer``: the PDDL text; ``task``: the result and how its plans map back.
"""

from .compiler import compile_pddl, estimate_pool
from .errors import UnsupportedFeature
from .relaxed import RelaxedAnalysis, relaxed_analysis
from .task import ActionInfo, PddlTask

__all__ = ["ActionInfo", "PddlTask", "RelaxedAnalysis", "UnsupportedFeature", "compile_pddl", "estimate_pool",
           "relaxed_analysis"]
