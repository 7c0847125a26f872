"""A plain interpreter of AGGL formulas: the test oracle for agm/matching.py.

The engine compiles preconditions and effects into closures and generated
code (``agm.matching.compile_condition``, ``compile_effect``, the matcher's
precondition test) and applies rules with incremental bookkeeping
(``agm.rewrite.CompiledRule.apply``).  This module reads the formula tree
(``agm.formula``) directly, every time, with no index and no shortcut, and
rewrites a state the way docs/semantics.md says in words:

- a term is the symbol the binding gives it, else the integer it spells, else
  unbound (``None``): a link atom with an unbound end is false (in an effect:
  no edit), ``(= a b)`` compares the two values;
- a quantifier ranges over the symbols whose type is the declared one or a
  subtype; in a condition, over the symbols of the state the condition is read
  in; ``when c e`` as a condition is the implication ``c -> e``;
- a rule application: created nodes get ids from ``state.next_id`` on, in the
  order ``Rule.created`` lists them; kept nodes are retyped; deleted nodes go
  with every link touching them; ``Rule.links_deleted`` are removed, then
  ``Rule.links_created`` added;
- then the effect: its conditions (``when``) are read in the state before the
  rule; its ``forall`` ranges (in id order, the first variable outermost) over
  the symbols after the rewrite with their new types (``effect_domain =
  after``) or over those before the rule (``before``); its edits -- ``+`` a
  link, ``-`` a link, retype a symbol -- apply in the order written
  (``effect_order = sequence``) or all deletions first (``deletes_first``,
  the other edits keeping their order); an added link with an end that is
  not a symbol after the rewrite (one the rule deleted) is dropped, and so is
  a retype of such a symbol.
"""

from __future__ import annotations

import itertools

from agm import formula as F
from agm.grammar import Rule, Semantics, TypeHierarchy, is_int


def value(term: str, b: dict):
    """The symbol ``term`` stands for under binding ``b``, or None."""
    if term in b:
        return b[term]
    if is_int(term):
        return int(term)
    return None


def symbols_of_type(types: dict[int, str], typ: str, hierarchy: TypeHierarchy) -> list[int]:
    """The symbols (in id order) whose type is ``typ`` or a subtype of it."""
    return sorted(i for i, t in types.items() if hierarchy.is_a(t, typ))


def assignments(vars_, b: dict, domain) -> list[dict]:
    """``b`` extended by every combination of values of the quantified
    ``vars_`` (the first variable outermost); ``domain(type)`` lists the values."""
    names = [v for v, _ in vars_]
    out = []
    for values in itertools.product(*(domain(t) for _, t in vars_)):
        b2 = dict(b)
        b2.update(zip(names, values))
        out.append(b2)
    return out


def holds(f: F.Formula, types: dict[int, str], links, b: dict, hierarchy: TypeHierarchy) -> bool:
    """Is the condition ``f`` true under ``b`` in the state (types, links)?"""
    def sub(g, b2=b):
        return holds(g, types, links, b2, hierarchy)

    def domain(typ):
        return symbols_of_type(types, typ, hierarchy)

    if isinstance(f, F.LinkAtom):
        s, d = value(f.src, b), value(f.dst, b)
        return s is not None and d is not None and (s, d, f.label) in links
    if isinstance(f, F.Eq):
        return value(f.a, b) == value(f.b, b)
    if isinstance(f, F.Not):
        return not sub(f.arg)
    if isinstance(f, F.And):
        return all(sub(a) for a in f.args)
    if isinstance(f, F.Or):
        return any(sub(a) for a in f.args)
    if isinstance(f, F.Forall):
        return all(sub(f.body, b2) for b2 in assignments(f.vars, b, domain))
    if isinstance(f, F.Exists):
        return any(sub(f.body, b2) for b2 in assignments(f.vars, b, domain))
    if isinstance(f, F.When):
        return (not sub(f.cond)) or sub(f.effect)
    raise ValueError(f"not a condition: {F.to_text(f)}")


def precondition_holds(rule: Rule, hierarchy: TypeHierarchy, state, b: dict) -> bool:
    """Does ``rule``'s precondition hold at the LHS match ``b`` in ``state``?"""
    if rule.precondition is None:
        return True
    return holds(rule.precondition, state.types, state.links, b, hierarchy)


def effect_edits(f: F.Formula, before, b: dict, hierarchy: TypeHierarchy, domain) -> list[tuple]:
    """The edits of effect ``f`` in the order written: ``("+", link)``,
    ``("-", link)``, ``("t", symbol, type)``.  Conditions are read in
    ``before``; ``domain(type)`` is what a ``forall`` ranges over."""
    if isinstance(f, F.LinkAtom):
        s, d = value(f.src, b), value(f.dst, b)
        return [] if s is None or d is None else [("+", (s, d, f.label))]
    if isinstance(f, F.Not) and isinstance(f.arg, F.LinkAtom):
        s, d = value(f.arg.src, b), value(f.arg.dst, b)
        return [] if s is None or d is None else [("-", (s, d, f.arg.label))]
    if isinstance(f, F.Retype):
        v = value(f.var, b)
        return [] if v is None else [("t", v, f.type)]
    if isinstance(f, F.And):
        return [e for a in f.args for e in effect_edits(a, before, b, hierarchy, domain)]
    if isinstance(f, F.Forall):
        return [e for b2 in assignments(f.vars, b, domain)
                for e in effect_edits(f.body, before, b2, hierarchy, domain)]
    if isinstance(f, F.When):
        if holds(f.cond, before.types, before.links, b, hierarchy):
            return effect_edits(f.effect, before, b, hierarchy, domain)
        return []
    raise ValueError(f"not an effect: {F.to_text(f)}")


def apply_rule(rule: Rule, hierarchy: TypeHierarchy, state, match: dict,
               semantics: Semantics | None = None) -> tuple[dict[int, str], frozenset, dict]:
    """The (types, links) after applying ``rule`` at the LHS match ``match``
    in ``state``, and the binding completed with the created symbols' ids.
    ``semantics`` defaults to the rule's own."""
    sem = semantics or rule.semantics
    b = dict(match)
    types = dict(state.types)
    next_id = state.next_id
    for n in rule.created:
        b[n] = next_id
        next_id += 1
        types[b[n]] = rule.rhs.nodes[n].type
    for n, t in rule.retyped.items():
        types[b[n]] = t
    gone = {b[n] for n in rule.deleted}
    for i in gone:
        del types[i]
    links = {k for k in state.links if k[0] not in gone and k[1] not in gone}
    for s, d, l in rule.links_deleted:
        links.discard((b[s], b[d], l))
    for s, d, l in rule.links_created:
        links.add((b[s], b[d], l))
    if rule.effect is not None:
        domain_types = dict(types) if sem.effect_domain == "after" else dict(state.types)
        edits = effect_edits(rule.effect, state, b, hierarchy,
                             lambda typ: symbols_of_type(domain_types, typ, hierarchy))
        if sem.effect_order == "deletes_first":
            edits = [e for e in edits if e[0] == "-"] + [e for e in edits if e[0] != "-"]
        for e in edits:
            if e[0] == "+":
                s, d, _ = e[1]
                if s in types and d in types:
                    links.add(e[1])
            elif e[0] == "-":
                links.discard(e[1])
            elif e[1] in types:
                types[e[1]] = e[2]
    return types, frozenset(links), b
