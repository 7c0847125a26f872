"""PDDL goal descriptions and effects as data.

Actions are built from these frozen classes and rendered by
``agm.pddl.writer``.  They compare and hash by value, so duplicate conjuncts
are dropped and the literals an action's precondition decides are recognised
in its effect conditions.  ``conj`` / ``disj`` / ``negate`` build them with
the light simplifications the output relies on (flattening, duplicates,
double negation); ``TRUE`` is the empty ``and``, ``FALSE`` the empty ``or``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True, slots=True)
class Atom:
    """A predicate applied to terms: ``(is-robot ?r)``, ``(idle)``."""
    pred: str
    args: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class Eq:
    a: str
    b: str


@dataclass(frozen=True, slots=True)
class Not:
    arg: Condition


@dataclass(frozen=True, slots=True)
class And:
    args: tuple[Condition, ...] = ()


@dataclass(frozen=True, slots=True)
class Or:
    args: tuple[Condition, ...] = ()


@dataclass(frozen=True, slots=True)
class Imply:
    cond: Condition
    then: Condition


@dataclass(frozen=True, slots=True)
class Forall:
    """A universal goal or a universal effect."""
    vars: tuple[str, ...]
    body: Condition


@dataclass(frozen=True, slots=True)
class Exists:
    vars: tuple[str, ...]
    body: Condition


@dataclass(frozen=True, slots=True)
class When:
    """A conditional effect."""
    cond: Condition
    effect: Condition


@dataclass(frozen=True, slots=True)
class Increase:
    """``(increase (total-cost) amount)``."""
    amount: int


Condition = Atom | Eq | Not | And | Or | Imply | Forall | Exists | When | Increase

TRUE: Condition = And()
FALSE: Condition = Or()
_ATOMIC = (Atom, Eq, Increase)


def conj(items: Iterable[Condition]) -> Condition:
    """The conjunction of ``items``, nested conjunctions flattened, duplicates dropped."""
    flat: list[Condition] = []
    for it in items:
        flat.extend(it.args if isinstance(it, And) else (it,))
    flat = list(dict.fromkeys(flat))
    return flat[0] if len(flat) == 1 else And(tuple(flat))


def disj(items: Iterable[Condition]) -> Condition:
    unique = list(dict.fromkeys(items))
    if TRUE in unique:
        return TRUE
    return unique[0] if len(unique) == 1 else Or(tuple(unique))


def negate(e: Condition) -> Condition:
    return e.arg if isinstance(e, Not) else Not(e)


def is_literal(e: Condition) -> bool:
    return isinstance(e.arg if isinstance(e, Not) else e, _ATOMIC)


def substitute(e: Condition, mapping: dict[str, str]) -> Condition:
    """``e`` with its terms (and quantified variables) renamed by ``mapping``."""
    m = mapping.get
    if isinstance(e, Atom):
        return Atom(e.pred, tuple(m(a, a) for a in e.args))
    if isinstance(e, Eq):
        return Eq(m(e.a, e.a), m(e.b, e.b))
    if isinstance(e, Not):
        return Not(substitute(e.arg, mapping))
    if isinstance(e, Increase):
        return e
    if isinstance(e, (And, Or)):
        return type(e)(tuple(substitute(x, mapping) for x in e.args))
    if isinstance(e, (Forall, Exists)):
        return type(e)(tuple(m(v, v) for v in e.vars), substitute(e.body, mapping))
    if isinstance(e, Imply):
        return Imply(substitute(e.cond, mapping), substitute(e.then, mapping))
    return When(substitute(e.cond, mapping), substitute(e.effect, mapping))


# -- simplification by what the precondition decides ------------------------------

def simplify(e: Condition, true: set[Condition], false: set[Condition]) -> Condition:
    """Simplify a condition knowing literals that hold (``true``) or do not
    (``false``) whenever it is evaluated: the action's precondition."""
    return _SIMPLIFY.get(type(e), _as_is)(e, true, false)


def _as_is(e: Condition, true: set[Condition], false: set[Condition]) -> Condition:
    return e


def _atom(e: Atom | Eq | Increase, true: set[Condition], false: set[Condition]) -> Condition:
    return TRUE if e in true else FALSE if e in false else e


def _not(e: Not, true: set[Condition], false: set[Condition]) -> Condition:
    r = simplify(e.arg, true, false)
    return FALSE if r == TRUE else TRUE if r == FALSE else negate(r)


def _and(e: And, true: set[Condition], false: set[Condition]) -> Condition:
    parts = [simplify(x, true, false) for x in e.args]
    if FALSE in parts:
        return FALSE
    parts = [x for x in parts if x != TRUE]
    return conj(parts) if parts else TRUE


def _or(e: Or, true: set[Condition], false: set[Condition]) -> Condition:
    parts = [simplify(x, true, false) for x in e.args]
    if TRUE in parts:
        return TRUE
    parts = [x for x in parts if x != FALSE]
    return disj(parts) if parts else FALSE


def _imply(e: Imply, true: set[Condition], false: set[Condition]) -> Condition:
    a, b = simplify(e.cond, true, false), simplify(e.then, true, false)
    if a == FALSE or b == TRUE:
        return TRUE
    if a == TRUE:
        return b
    return Imply(a, b) if b != FALSE else negate(a)


def _quantified(e: Forall | Exists, true: set[Condition], false: set[Condition]) -> Condition:
    body = simplify(e.body, true, false)
    return body if body in (TRUE, FALSE) else type(e)(e.vars, body)


# Each handler takes the condition type it is keyed by; the table holds them all,
# so their first parameter is Any here.
_SIMPLIFY: dict[type[Condition], Callable[[Any, set[Condition], set[Condition]], Condition]] = {
    Atom: _atom, Eq: _atom, Increase: _atom, Not: _not, And: _and, Or: _or, Imply: _imply, Forall: _quantified,
    Exists: _quantified}


def simplify_effect(e: Condition, true: set[Condition], false: set[Condition]) -> Condition | None:
    """Simplify the conditions of an effect; None when it never applies."""
    if isinstance(e, And):
        parts = [x for x in (simplify_effect(a, true, false) for a in e.args) if x is not None]
        return conj(parts) if parts else None
    if isinstance(e, Forall):
        body = simplify_effect(e.body, true, false)
        return None if body is None else Forall(e.vars, body)
    if isinstance(e, When):
        return _simplify_when(e, true, false)
    return e


def _simplify_when(e: When, true: set[Condition], false: set[Condition]) -> Condition | None:
    c = simplify(e.cond, true, false)
    if c == FALSE:
        return None
    body = simplify_effect(e.effect, true, false)
    if body is None:
        return None
    if c == TRUE or body == Not(c):  # (when L (not L)) is (not L)
        return body
    return When(c, body)
