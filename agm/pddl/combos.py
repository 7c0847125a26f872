"""Combo rules as a locked sequence of actions.

``begin-C`` (the combo's cost) takes the ``(idle)`` lock, one action per part
(and a ``skip`` action per optional part) in order, each part action bound to
the ``where:`` equivalence classes through ``(C-bind-I ?x)`` predicates, then
``end-C`` (only if some part was applied) releases the lock.  Every other
action and the goal need ``(idle)``, so a combo is one indivisible step and
maps back to one ``Step``.  As in ``agm.rewrite``, the parts' own ``dormant``
flags are not checked inside a combo, the parts' ``activates`` apply, and the
combo's own ``activates`` applies at ``end-C``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TypeVar

from ..grammar import ComboPart, ComboRule, Grammar
from .actions import Action
from .conditions import Atom, Condition, Forall, Not
from .formulas import Formulas
from .names import sanitise
from .rules import encode_rule
from .select import plain_rule
from .task import ActionInfo

IDLE = Atom("idle")

_T = TypeVar("_T")

# How a part binds one of its classes: (class, the part's variable, already bound).
Binding = tuple[int, str, bool]


@dataclass
class ComboActions:
    actions: list[Action] = field(default_factory=list)
    predicates: list[Atom] = field(default_factory=list)  # the combo's own, as declared


class _Classes:
    """The ``where:`` equivalence classes, and when each is bound."""

    def __init__(self, c: ComboRule, grammar: Grammar):
        self.of: dict[tuple[str, str], int] = {}
        for i, eq in enumerate(c.where):
            for ref in eq:
                self.of[ref] = i  # a reference in two lines: the later wins, as in agm.rewrite
        self.touches = [{self.of[(p.alias, v)] for v in plain_rule(grammar, p.rule).variables
                         if (p.alias, v) in self.of} for p in c.parts]
        # Whether a class is bound before part k: 'no', 'yes' (an earlier
        # mandatory part binds it) or 'maybe' (only optional ones do).
        self.status: list[dict[int, str]] = []
        for k in range(len(c.parts)):
            st = {}
            for i in self.touches[k]:
                earlier = [c.parts[j] for j in range(k) if i in self.touches[j]]
                st[i] = "no" if not earlier else "yes" if any(not p.optional for p in earlier) else "maybe"
            self.status.append(st)
        self.read = {i for st in self.status for i, x in st.items() if x != "no"}     # needs (bind-I ?x)
        self.maybe = {i for st in self.status for i, x in st.items() if x == "maybe"}  # needs (bound-I)

    def later(self, k: int) -> set[int]:
        """Classes a part after part k touches."""
        return set().union(*self.touches[k + 1:]) if k + 1 < len(self.touches) else set()


class ComboEncoder:
    """begin / part (one per binding variant) / skip / end actions of a combo."""

    def __init__(self, c: ComboRule, cost: float, formulas: Formulas, grammar: Grammar):
        self.c, self.cost, self.formulas, self.grammar = c, cost, formulas, grammar
        vocab = formulas.vocab
        self.preds, self.acts = vocab.predicate_names, vocab.action_names
        self.cname = vocab.action_name[c.name]
        self.classes = cl = _Classes(c, grammar)
        n = len(c.parts)
        self.at = [self._pred(("at", k), f"at-{k}") for k in range(n + 1)]
        # None when a mandatory part guarantees that one was applied (no guard needed)
        self.applied = self._pred(("applied",), "applied") if all(p.optional for p in c.parts) else None
        self.bound = {i: self._pred(("bound", i), f"bound-{i}") for i in sorted(cl.maybe)}
        self.bind = {i: self._pred(("bind", i), f"bind-{i}") for i in sorted(cl.read)}

    def _pred(self, key: tuple[str | int, ...], suffix: str) -> str:
        return self.preds.get(("C", self.c.name, *key), f"{self.cname}-{suffix}", raw=True)

    def _act(self, key: tuple[str | int, ...], text: str) -> str:
        return self.acts.get((key[0], self.c.name, *key[1:]), text, raw=True)

    def encode(self) -> ComboActions:
        out = ComboActions(predicates=self._declarations())
        out.actions.append(self._begin())
        for k, part in enumerate(self.c.parts):
            out.actions += self._part(k, part)
            if part.optional:
                out.actions.append(self._skip(k, part))
        out.actions.append(self._end())
        return out

    def _declarations(self) -> list[Atom]:
        out = [Atom(p) for p in self.at] + ([Atom(self.applied)] if self.applied is not None else [])
        return out + [Atom(p) for p in self.bound.values()] + [Atom(p, ("?x",)) for p in self.bind.values()]

    def _begin(self) -> Action:
        c = self.c
        pre: list[Condition] = [IDLE]
        if c.needs_activation:
            pre.append(Atom(self.formulas.vocab.activated_pred[c.name]))
        return Action(self._act(("B",), f"begin-{self.cname}"), ActionInfo("combo-begin", c.name, []), [], pre,
                      [Not(IDLE), Atom(self.at[0])], self.cost)

    def _variants(self, k: int, part: ComboPart) -> list[list[Binding]]:
        """The ways part k can bind its classes: (class, variable, already
        bound) for each; none when two of its variables share a class (one
        symbol: the part never applies)."""
        r = plain_rule(self.grammar, part.rule)
        mine: dict[int, list[str]] = {}
        for v in r.variables:
            if (part.alias, v) in self.classes.of:
                mine.setdefault(self.classes.of[(part.alias, v)], []).append(v)
        if not all(len(vs) == 1 for vs in mine.values()):
            return []
        status = self.classes.status[k]
        options: list[list[Binding]] = []
        for i, (v,) in mine.items():
            opts: list[Binding] = []
            if status[i] != "no" and v not in r.created:  # a created symbol is new
                opts.append((i, v, True))
            if status[i] != "yes":
                opts.append((i, v, False))
            options.append(opts)
        return _product(options)

    def _part(self, k: int, part: ComboPart) -> list[Action]:
        r = plain_rule(self.grammar, part.rule)
        alias = sanitise(part.alias)
        variants = self._variants(k, part)
        out = []
        for vi, variant in enumerate(variants):
            body = encode_rule(r, self.formulas, check_dormant=False)
            pre = [Atom(self.at[k]), *body.pre]
            eff = [*body.eff, Not(Atom(self.at[k])), Atom(self.at[k + 1])]
            if self.applied is not None:
                eff.append(Atom(self.applied))
            self._bind_classes(k, variant, dict(body.params), pre, eff)
            suffix = f"-{alias}" + (f"-v{vi + 1}" if len(variants) > 1 else "")
            name = self._act(("P", k, vi), f"{self.cname}-{k + 1}{suffix}")
            info = ActionInfo("combo-part", self.c.name, [v for v, _ in body.params], part.alias, list(r.created))
            out.append(Action(name, info, body.params, pre, eff, 0))
        return out

    def _bind_classes(self, k: int, variant: list[Binding], P: dict[str, str], pre: list[Condition],
                      eff: list[Condition]) -> None:
        """A bound class is read (``bind-I``); an unbound one is bound here
        for the later parts that touch it."""
        later = self.classes.later(k)
        for i, v, is_bound in variant:
            if is_bound:
                pre.append(Atom(self.bind[i], (P[v],)))
                continue
            if self.classes.status[k][i] == "maybe":
                pre.append(Not(Atom(self.bound[i])))
            if i in later:
                eff.append(Atom(self.bind[i], (P[v],)))
                if i in self.classes.maybe:
                    eff.append(Atom(self.bound[i]))

    def _skip(self, k: int, part: ComboPart) -> Action:
        name = self._act(("S", k), f"{self.cname}-{k + 1}-skip-{sanitise(part.alias)}")
        return Action(name, ActionInfo("combo-skip", self.c.name, []), [], [Atom(self.at[k])],
                      [Not(Atom(self.at[k])), Atom(self.at[k + 1])], 0)

    def _end(self) -> Action:
        c, n = self.c, len(self.c.parts)
        applied = [] if self.applied is None else [Atom(self.applied)]
        pre: list[Condition] = [Atom(self.at[n]), *applied]
        eff: list[Condition] = [Not(Atom(self.at[n])), IDLE, *(Not(a) for a in applied)]
        eff += [Not(Atom(self.bound[i])) for i in sorted(self.classes.maybe)]
        eff += [Forall(("?x",), Not(Atom(self.bind[i], ("?x",)))) for i in sorted(self.classes.read)]
        activated = self.formulas.vocab.activated_pred
        eff += [Atom(activated[a]) for a in c.activates if a in activated]  # after its parts (agm.rewrite)
        return Action(self._act(("E",), f"end-{self.cname}"), ActionInfo("combo-end", c.name, []), [], pre, eff, 0)


def encode_combo(c: ComboRule, cost: float, formulas: Formulas, grammar: Grammar) -> ComboActions:
    return ComboEncoder(c, cost, formulas, grammar).encode()


def _product(options: list[list[_T]]) -> list[list[_T]]:
    out: list[list[_T]] = [[]]
    for opts in options:
        out = [o + [x] for o in out for x in opts]
    return out
