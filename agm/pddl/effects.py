"""A rule's ``effect{}`` as PDDL effects.

**effect{}** formulas become (universally quantified) conditional effects,
conditions read in the state before the rule exactly like the native engine.
Three details keep the result identical to ``CompiledRule.apply``: additions
that may touch a symbol deleted by the rule are guarded by ``(not (= ..))``;
additions to a constant symbol (``(l x 5)``) are guarded by ``(alive s5)``
when rules delete symbols (the engine drops atoms on symbols that are gone);
because the engine applies effect deletions *after* the RHS's link creation
(whereas in PDDL an add beats a delete), an RHS link that the effect may
delete is added under the negation of the deleting condition; and, as the
original applies an effect's literals in order, an effect addition that a
later deletion may cancel gets the same guard (unless the grammar chose
``effect_order = deletes_first``: PDDL's own reading).  An effect ``forall``
ranges over the symbols after the rewrite: its variable's type condition also
admits the symbols the rule creates or retypes into the type, and leaves out
those it deletes or retypes away.  ``retype`` in an effect is not exported
(``UnsupportedFeature``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from .. import formula as F
from ..grammar import Rule
from .conditions import TRUE, Atom, Condition, Eq, Exists, Forall, Not, When, conj, disj, negate, substitute
from .errors import UnsupportedFeature
from .formulas import CONSTANT, QUANTIFIED, VAR, Formulas, Scope, Term


@dataclass(frozen=True)
class LinkLiteral:
    """One link literal of a flattened effect: under the universal variables
    ``qvars`` ((PDDL name, type) pairs) and the conditions ``conds`` (all in
    the state before the rule), ``src -label-> dst`` is added or deleted."""
    qvars: tuple[tuple[str, str], ...]
    conds: tuple[Condition, ...]
    positive: bool
    label: str
    src: Term
    dst: Term


class RuleEffects:
    """The effect{} of one rule body, whose parameters are ``params``."""

    def __init__(self, rule: Rule, params: dict[str, str], formulas: Formulas, scope: Scope):
        self.rule, self.params, self.formulas, self.scope = rule, params, formulas, scope
        self.vocab = formulas.vocab

    # -- flattening -----------------------------------------------------------------
    def flatten(self, f: F.Formula, ctx: str) -> list[LinkLiteral]:
        out: list[LinkLiteral] = []
        self._flatten(f, self.scope, (), (), out, ctx)
        return out

    def _flatten(self, f: F.Formula, scope: Scope, qvars: tuple[tuple[str, str], ...], conds: tuple[Condition, ...],
                 out: list[LinkLiteral], ctx: str) -> None:
        a = f.arg if isinstance(f, F.Not) else f
        if isinstance(a, F.LinkAtom):  # a link atom or a negated one
            out.append(LinkLiteral(qvars, conds, isinstance(f, F.LinkAtom), a.label, self.formulas.term(a.src, scope),
                                   self.formulas.term(a.dst, scope)))
        elif isinstance(f, F.And):
            for a in f.args:
                self._flatten(a, scope, qvars, conds, out, ctx)
        elif isinstance(f, F.Forall):
            inner, fresh = scope.quantify(f.vars)
            domains = tuple(self.domain(t, q) for q, t in fresh)
            self._flatten(f.body, inner, (*qvars, *fresh), (*conds, *domains), out, ctx)
        elif isinstance(f, F.When):
            c = self.formulas.condition(f.cond, scope, ctx)
            self._flatten(f.effect, scope, qvars, (*conds, c), out, ctx)
        else:
            raise UnsupportedFeature(_not_an_effect(f, ctx))

    def domain(self, t: str, pv: str) -> Condition:
        """``pv`` is a symbol an effect's ``forall pv:t`` ranges over: as the
        original, the symbols after the rewrite (created ones in, deleted ones
        out, retyped ones by their new type) unless the grammar chose
        ``effect_domain = before``."""
        base = Atom(self.vocab.type_pred[t], (pv,))
        r, P = self.rule, self.params
        if r.semantics.effect_domain == "before":
            return base
        is_a, overlap = self.vocab.th.is_a, self.vocab.overlap
        ins = [P[c] for c in r.created if is_a(r.rhs.nodes[c].type, t)]
        ins += [P[v] for v, new in r.retyped.items() if is_a(new, t)]
        outs = [P[v] for v, new in r.retyped.items() if not is_a(new, t) and overlap(r.lhs.nodes[v].type, t)]
        outs += [P[d] for d in r.deleted if overlap(r.lhs.nodes[d].type, t)]
        before = conj([base, *(Not(Eq(pv, x)) for x in outs)]) if outs else base
        return disj([before, *(Eq(pv, x) for x in ins)]) if ins else before

    # -- what a deletion cancels ---------------------------------------------------
    def cancelled(self, add: LinkLiteral, later: LinkLiteral) -> Condition | None:
        """The condition (pre-state) under which the effect deletion ``later``,
        written after the addition ``add``, removes the same link -- the later
        literal wins in the original -- or None if it never does."""
        created = set(self.rule.created)
        shared = {q for q, _ in add.qvars}
        subst: dict[str, str] = {}
        checks: list[Condition] = []
        for ta, td in ((add.src, later.src), (add.dst, later.dst)):
            if td.kind == QUANTIFIED and td.name not in shared:
                if td.name in subst and subst[td.name] != ta.name:
                    checks.append(Eq(subst[td.name], ta.name))
                else:
                    subst[td.name] = ta.name
            elif ta.kind == td.kind and ta.kind in (VAR, CONSTANT):
                if ta.name != td.name:
                    return None  # two rule variables (an injective match), or two ids
            elif CONSTANT in (ta.kind, td.kind) and any(t.kind == VAR and t.of in created for t in (ta, td)):
                return None  # a created symbol is no constant of the world
            elif ta.name != td.name:
                checks.append(Eq(ta.name, td.name))
        rest = tuple(q for q, _ in later.qvars if q not in subst and q not in shared)
        return _deleting(later.conds, subst, rest, checks)

    def clash(self, deletion: LinkLiteral, s: str, d: str) -> Condition | None:
        """The condition (pre-state) under which an effect deletion removes the
        RHS-created link (s, d), or None if it never does."""
        created = self.rule.created
        subst: dict[str, str] = {}
        checks: list[Condition] = []
        for term, var in ((deletion.src, s), (deletion.dst, d)):
            pvar = self.params[var]
            if term.kind == VAR:
                if term.of != var:
                    return None  # distinct rule variables are distinct symbols
            elif term.kind == CONSTANT:
                if var in created:
                    return None
                checks.append(Eq(pvar, term.name))
            else:  # quantified: its domain condition (in conds) says whether it may be var
                if var in created and self.rule.semantics.effect_domain == "before":
                    return None
                if term.name in subst and subst[term.name] != pvar:
                    return None
                subst[term.name] = pvar
        rest = tuple(q for q, _ in deletion.qvars if q not in subst)
        return _deleting(deletion.conds, subst, rest, checks)

    def in_order(self, literals: list[LinkLiteral]) -> list[LinkLiteral]:
        """Effect literals with each addition conditioned on no later deletion
        of the same link (PDDL lets additions win; the original applies the
        literals in order); additions a later deletion always cancels go."""
        out = []
        for i, e in enumerate(literals):
            clashes = [] if not e.positive else [
                c for later in literals[i + 1:] if not later.positive and later.label == e.label
                for c in [self.cancelled(e, later)] if c is not None]
            if not clashes:
                out.append(e)
            elif TRUE not in clashes:
                out.append(replace(e, conds=(*e.conds, negate(disj(clashes)))))
        return out

    # -- the PDDL effects ----------------------------------------------------------
    def created_link(self, s: str, d: str, label: str, deletions: list[LinkLiteral]) -> Condition | None:
        """The effect adding the RHS-created link (s, d): unconditional, or
        guarded against the effect deletions that remove it again (None: one
        always does)."""
        atom = Atom(self.vocab.link_pred[label], (self.params[s], self.params[d]))
        clash = [c for e in deletions if not e.positive and e.label == label
                 for c in [self.clash(e, s, d)] if c is not None]
        if not clash:
            return atom
        cond = disj(clash)
        return When(negate(cond), atom) if cond != TRUE else None

    def grouped(self, literals: list[LinkLiteral]) -> list[Condition]:
        """The literals as effects, one per (universal variables, conditions)."""
        groups: dict[tuple[tuple[str, ...], tuple[Condition, ...]], list[Condition]] = {}
        for e in literals:
            guards = self._guards(e)
            if guards is None:
                continue  # the engine drops atoms on deleted symbols
            lit = Atom(self.vocab.link_pred[e.label], (e.src.name, e.dst.name))
            key = (tuple(q for q, _ in e.qvars), tuple(dict.fromkeys([*e.conds, *guards])))
            groups.setdefault(key, []).append(lit if e.positive else Not(lit))
        out = []
        for (qv, conds), lits in groups.items():
            body = conj(lits)
            if conds:
                body = When(conj(list(conds)), body)
            out.append(Forall(qv, body) if qv else body)
        return out

    def _guards(self, e: LinkLiteral) -> list[Condition] | None:
        """Extra conditions of an addition that may touch a symbol the rule
        deletes or a constant that may be gone; None if it surely touches a
        deleted one."""
        if not e.positive:
            return []
        r, P = self.rule, self.params
        if any(t.kind == VAR and t.of in r.deleted for t in (e.src, e.dst)):
            return None
        out: list[Condition] = []
        for t in (e.src, e.dst):
            if t.kind == VAR:
                continue
            if t.kind == CONSTANT and t.of in self.vocab.alive:
                out.append(Atom("alive", (t.name,)))
            for dv in r.deleted:
                # a constant (``of``: its id), or a quantified variable (``of``: its type)
                if isinstance(t.of, int) or self.vocab.overlap(t.of, r.lhs.nodes[dv].type):
                    out.append(Not(Eq(t.name, P[dv])))
        return out


def _deleting(conds: tuple[Condition, ...], subst: dict[str, str], rest: tuple[str, ...],
              checks: list[Condition]) -> Condition:
    """``conds`` with the deletion's variables bound by ``subst``, the others
    (``rest``) existential, and ``checks`` on top."""
    cond = substitute(conj(list(conds)), subst) if conds else TRUE
    if rest:
        cond = Exists(rest, cond)
    return conj([*checks, cond]) if checks or cond != TRUE else TRUE


def _not_an_effect(f: F.Formula, ctx: str) -> str:
    if isinstance(f, F.Not):
        return f"{ctx}: effects can only negate link atoms, found {F.to_text(f)}"
    if isinstance(f, F.Retype):
        return (f"{ctx}: {F.to_text(f)} (retype in an effect) has no PDDL export yet; "
                f"the native planner handles it")
    return f"{ctx}: '{type(f).__name__.lower()}' cannot be an effect: {F.to_text(f)}"
