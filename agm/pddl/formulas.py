"""AGGL formulas (``agm.formula``) as PDDL goal descriptions.

**precondition{}** formulas become PDDL goal descriptions (``or``,
``exists``, ``forall`` via ``imply``).  A universal quantifier in a
precondition makes Fast Downward create axioms (see ``agm.fastdownward``
for the search configuration that is then used).  Every quantified variable
requires its type predicate, so a deleted symbol is never matched again.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from itertools import count
from typing import Any

from .. import formula as F
from ..grammar import is_int
from .conditions import FALSE, TRUE, Atom, Condition, Eq, Exists, Forall, Imply, conj, disj, negate
from .errors import UnsupportedFeature
from .names import sanitise
from .vocabulary import Vocabulary, obj

VAR, QUANTIFIED, CONSTANT = "r", "q", "c"


@dataclass(frozen=True)
class Term:
    """A term of an action: ``kind`` VAR (a rule or mission variable; ``of``:
    its grammar name), QUANTIFIED (``of``: its type) or CONSTANT (``of``: the
    symbol id); ``name``: the PDDL term."""
    kind: str
    name: str
    of: str | int


class Scope:
    """The terms one action's formulas may use.  Quantified variables are
    numbered per action (``?x-1``, ``?x-2``, ...), so they never clash."""

    def __init__(self, env: dict[str, Term], numbers: Iterator[int] | None = None):
        self.env = env
        self._numbers = numbers if numbers is not None else count(1)  # shared by the nested scopes

    def quantify(self, qvars: Iterable[tuple[str, str]]) -> tuple[Scope, list[tuple[str, str]]]:
        """A scope in which the ``(name, type)`` pairs ``qvars`` are bound to
        fresh variables, and those variables as (PDDL name, type) pairs."""
        env = dict(self.env)
        fresh = []
        for v, t in qvars:
            env[v] = Term(QUANTIFIED, f"?{sanitise(v)}-{next(self._numbers)}", t)
            fresh.append((env[v].name, t))
        return Scope(env, self._numbers), fresh


class Formulas:
    """Translates formulas; records the world symbols they name."""

    def __init__(self, vocab: Vocabulary):
        self.vocab = vocab
        self.constants: set[int] = set()  # world symbols named by a formula or the mission

    def constant(self, sid: int) -> Term:
        self.constants.add(sid)
        return Term(CONSTANT, obj(sid), sid)

    def term(self, t: str, scope: Scope) -> Term:
        if t in scope.env:
            return scope.env[t]
        if is_int(t):
            return self.constant(int(t))
        raise UnsupportedFeature(f"unknown term '{t}'")

    def condition(self, f: F.Formula, scope: Scope, ctx: str) -> Condition:
        """A precondition / effect condition as a PDDL goal description."""
        handler = _CONDITIONS.get(type(f))
        if handler is None:
            raise UnsupportedFeature(f"{ctx}: cannot compile {type(f).__name__}")
        return handler(self, f, scope, ctx)

    def _link(self, f: F.LinkAtom, scope: Scope, ctx: str) -> Condition:
        return Atom(self.vocab.link_pred[f.label], (self.term(f.src, scope).name, self.term(f.dst, scope).name))

    def _eq(self, f: F.Eq, scope: Scope, ctx: str) -> Condition:
        a, b = self.term(f.a, scope).name, self.term(f.b, scope).name
        return TRUE if a == b else Eq(a, b)

    def _not(self, f: F.Not, scope: Scope, ctx: str) -> Condition:
        inner = self.condition(f.arg, scope, ctx)
        return FALSE if inner == TRUE else negate(inner)

    def _and(self, f: F.And, scope: Scope, ctx: str) -> Condition:
        return conj([self.condition(a, scope, ctx) for a in f.args]) if f.args else TRUE

    def _or(self, f: F.Or, scope: Scope, ctx: str) -> Condition:
        return disj([self.condition(a, scope, ctx) for a in f.args]) if f.args else FALSE

    def _quantified(self, f: F.Forall | F.Exists, scope: Scope, ctx: str) -> Condition:
        inner, qvars = scope.quantify(f.vars)
        types = [Atom(self.vocab.type_pred[t], (q,)) for q, t in qvars]
        body = self.condition(f.body, inner, ctx)
        names = tuple(q for q, _ in qvars)
        if isinstance(f, F.Forall):
            return Forall(names, Imply(conj(types), body))
        return Exists(names, conj([*types, body]))

    def _when(self, f: F.When, scope: Scope, ctx: str) -> Condition:
        # As a condition: the condition implies the effect.
        return Imply(self.condition(f.cond, scope, ctx), self.condition(f.effect, scope, ctx))


# Each handler takes the formula type it is keyed by; the table holds them all,
# so their formula parameter is Any here.
_CONDITIONS: dict[type[F.Formula], Callable[[Formulas, Any, Scope, str], Condition]] = {
    F.LinkAtom: Formulas._link, F.Eq: Formulas._eq, F.Not: Formulas._not, F.And: Formulas._and, F.Or: Formulas._or,
    F.Forall: Formulas._quantified, F.Exists: Formulas._quantified, F.When: Formulas._when}
