"""A rule as an action body: parameters, preconditions, effects.

* **Matching is injective**: ``(not (= ?a ?b))`` is emitted only for pairs of
  parameters whose types can overlap (share a descendant).
* A **negated LHS link** is a negative precondition; what a **negated RHS
  link** does comes from ``Rule.links_created`` / ``links_deleted``
  (``agm.grammar.Semantics``: created, as the original, or absent afterwards).
* **Retyping** to ``B`` deletes the ``is-`` predicates the old type can have
  that ``B`` lacks and adds ``B``'s ancestors.
* **Deleting** a symbol deletes every ``is-`` predicate it can have and, with
  one universal effect, every link touching it.  Every parameter and every
  quantified variable requires an ``is-`` predicate, so a deleted object is
  never matched again: no ``alive`` predicate is needed.
* **Creating** takes the rule's next pool instance (``agm.pddl.pool``).
* ``effect{}``: ``agm.pddl.effects``.
"""

from __future__ import annotations

from ..grammar import Rule
from . import pool
from .actions import Body
from .conditions import TRUE, And, Atom, Condition, Eq, Forall, Not, conj, is_literal, simplify_effect
from .effects import RuleEffects
from .formulas import VAR, Formulas, Scope, Term
from .names import Names
from .vocabulary import Vocabulary


def encode_rule(r: Rule, formulas: Formulas, check_dormant: bool = True) -> Body:
    """Parameters, preconditions and effects of a rule (``check_dormant``:
    False inside a combo)."""
    vocab = formulas.vocab
    params = _parameters(r)
    P = dict(params)
    scope = Scope({v: Term(VAR, pv, v) for v, pv in params})
    ctx = f"rule '{r.name}'"
    pre = _match(r, P, formulas)
    if check_dormant and r.needs_activation:
        pre.append(Atom(vocab.activated_pred[r.name]))
    if r.precondition is not None:
        c = formulas.condition(r.precondition, scope, ctx + " precondition")
        if c != TRUE:
            pre.append(c)
    eff: list[Condition] = []
    if r.created:
        take_pre, take_eff = pool.take_instance(vocab.pools[r.name], [P[v] for v in r.created])
        pre += take_pre
        eff += take_eff + _created_types(r, P, vocab)
    eff += _retypes(r, P, vocab) + _deletions(r, P, vocab)
    eff += [Not(Atom(vocab.link_pred[l], (P[s], P[d]))) for s, d, l in r.links_deleted
            if s not in r.created and d not in r.created]
    eff += _link_effects(r, P, formulas, scope, ctx)
    eff += [Atom(vocab.activated_pred[a]) for a in r.activates if a in vocab.activated_pred]
    return Body(params, pre, _simplified(pre, eff))


def _parameters(r: Rule) -> list[tuple[str, str]]:
    """(grammar variable, PDDL variable): the LHS nodes, then the created ones."""
    names = Names()
    return [(v, "?" + names.get(v, v)) for v in [*r.lhs.nodes, *r.created]]


def _match(r: Rule, P: dict[str, str], formulas: Formulas) -> list[Condition]:
    """The LHS as preconditions: types, injectivity, links."""
    vocab = formulas.vocab
    lhs = r.lhs.nodes
    pre: list[Condition] = [Atom(vocab.type_pred[n.type], (P[v],)) for v, n in lhs.items()]
    names = list(lhs)
    for i, a in enumerate(names):
        pre += [Not(Eq(P[a], P[b])) for b in names[i + 1:] if vocab.overlap(lhs[a].type, lhs[b].type)]
    for l in r.lhs.links:
        atom = Atom(vocab.link_pred[l.label], (P[l.src], P[l.dst]))
        pre.append(Not(atom) if l.negated else atom)
    return pre


def _created_types(r: Rule, P: dict[str, str], vocab: Vocabulary) -> list[Condition]:
    return [Atom(vocab.type_pred[t], (P[v],)) for v in r.created for t in sorted(vocab.preds_of(r.rhs.nodes[v].type))]


def _retypes(r: Rule, P: dict[str, str], vocab: Vocabulary) -> list[Condition]:
    out: list[Condition] = []
    for v, new in r.retyped.items():
        old = r.lhs.nodes[v].type
        keep = vocab.preds_of(new)
        out += [Not(Atom(vocab.type_pred[t], (P[v],))) for t in sorted(vocab.types_of(old) - keep)]
        out += [Atom(vocab.type_pred[t], (P[v],)) for t in sorted(keep - vocab.surely_of(old))]
    return out


def _deletions(r: Rule, P: dict[str, str], vocab: Vocabulary) -> list[Condition]:
    """Every type predicate and every link touching a deleted symbol."""
    out: list[Condition] = []
    for v in r.deleted:
        out += [Not(Atom(vocab.type_pred[t], (P[v],))) for t in sorted(vocab.types_of(r.lhs.nodes[v].type))]
        if vocab.alive:
            out.append(Not(Atom("alive", (P[v],))))
        if vocab.labels:
            dels = []
            for l in sorted(vocab.labels):
                lp = vocab.link_pred[l]
                dels += [Not(Atom(lp, (P[v], "?del-other"))), Not(Atom(lp, ("?del-other", P[v])))]
            out.append(Forall(("?del-other",), conj(dels)))
    return out


def _link_effects(r: Rule, P: dict[str, str], formulas: Formulas, scope: Scope, ctx: str) -> list[Condition]:
    """The RHS's created links and the effect{} (conditions in the pre-state)."""
    effects = RuleEffects(r, P, formulas, scope)
    literals = effects.flatten(r.effect, ctx + " effect") if r.effect is not None else []
    out = [e for s, d, l in r.links_created if (e := effects.created_link(s, d, l, literals)) is not None]
    if r.semantics.effect_order == "sequence":
        literals = effects.in_order(literals)
    return out + effects.grouped(literals)


def _simplified(pre: list[Condition], eff: list[Condition]) -> list[Condition]:
    """Effects with the conditions the precondition decides removed."""
    true: set[Condition] = {p for p in pre if is_literal(p) and not isinstance(p, Not)}
    false = {p.arg for p in pre if is_literal(p) and isinstance(p, Not)}
    out: list[Condition] = []
    for e in eff:
        s = simplify_effect(e, true, false)
        if s is not None:
            out.extend(s.args if isinstance(s, And) else [s])
    return out
