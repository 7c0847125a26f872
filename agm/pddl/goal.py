"""The mission as the PDDL goal.

Numeric ids are constants (world objects; a missing one raises
``agm.mission.MissionError``).  A mission with variables (or with a
precondition that is not a conjunction of literals) becomes the zero-cost
action ``achieve-mission`` whose parameters are the variables and whose
precondition is the mission pattern (types, injectivity, links, negated
links, precondition); the goal is ``(mission-achieved)``.  No ``exists``
goal, so optimal search needs no axioms.  Otherwise the goal is the
conjunction itself.
"""

from __future__ import annotations

from ..grammar import Mission
from .actions import Action
from .conditions import TRUE, Atom, Condition, Eq, Not, conj, is_literal
from .formulas import VAR, Formulas, Scope, Term
from .names import Names
from .task import ActionInfo

ACHIEVED = Atom("mission-achieved")


def encode_mission(m: Mission, formulas: Formulas, idle: bool) -> tuple[Action | None, Condition]:
    """(the achieve-mission action or None, the goal)."""
    names = Names()
    params = [(v, "?" + names.get(v, v)) for v in m.variables]
    env = {v: Term(VAR, pv, v) for v, pv in params}
    env.update({c: formulas.constant(sid) for c, sid in m.constants.items()})
    pre: list[Condition] = [Atom("idle")] if idle else []
    pre += _pattern(m, {n: t.name for n, t in env.items()}, formulas)
    if m.precondition is not None:
        c = formulas.condition(m.precondition, Scope(env), "mission precondition")
        if c != TRUE:
            pre.append(c)
    if not params and all(is_literal(p) for p in pre):
        return None, conj(pre) if pre else TRUE
    info = ActionInfo("goal", None, [v for v, _ in params])
    return Action("achieve-mission", info, params, pre, [ACHIEVED], 0), ACHIEVED


def _pattern(m: Mission, T: dict[str, str], formulas: Formulas) -> list[Condition]:
    """The mission pattern: types, injectivity, links."""
    vocab = formulas.vocab
    nodes = m.pattern.nodes
    pre: list[Condition] = [Atom(vocab.type_pred[node.type], (T[n],)) for n, node in nodes.items()]
    names = list(nodes)
    consts = set(m.constants)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if a in consts and b in consts:
                continue  # distinct ids are distinct objects
            if vocab.overlap(nodes[a].type, nodes[b].type):
                pre.append(Not(Eq(T[a], T[b])))
    for l in m.pattern.links:
        atom = Atom(vocab.link_pred[l.label], (T[l.src], T[l.dst]))
        pre.append(Not(atom) if l.negated else atom)
    return pre
