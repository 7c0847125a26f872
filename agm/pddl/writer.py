"""PDDL text from the task's data: conditions rendered, long ones broken
over lines, the requirements the actions use, the domain and the problem."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .actions import Action
from .conditions import TRUE, And, Atom, Condition, Eq, Exists, Forall, Imply, Increase, Not, Or, When, conj, is_literal

WIDTH = 100
_REQ_ORDER = [":strips", ":negative-preconditions", ":equality", ":disjunctive-preconditions",
              ":existential-preconditions", ":universal-preconditions", ":conditional-effects",
              ":action-costs"]

# The conditions that are not atomic: pretty() may break them over lines.
_Compound = Not | And | Or | Imply | Forall | Exists | When


# -- conditions ---------------------------------------------------------------------

def render(e: Condition) -> str:
    """``e`` on one line."""
    return _RENDER[type(e)](e)


def _connective(head: str) -> Callable[[And | Or], str]:
    def text(e: And | Or) -> str:
        return "(" + " ".join([head, *map(render, e.args)]) + ")"
    return text


def _quantifier(head: str) -> Callable[[Forall | Exists], str]:
    def text(e: Forall | Exists) -> str:
        return f"({head} ({' '.join(e.vars)}) {render(e.body)})"
    return text


# Each renderer takes the condition type it is keyed by; the table holds them all,
# so their parameter is Any here.
_RENDER: dict[type[Condition], Callable[[Any], str]] = {
    Atom: lambda e: "(" + " ".join((e.pred, *e.args)) + ")",
    Eq: lambda e: f"(= {e.a} {e.b})",
    Not: lambda e: f"(not {render(e.arg)})",
    And: _connective("and"),
    Or: _connective("or"),
    Imply: lambda e: f"(imply {render(e.cond)} {render(e.then)})",
    Forall: _quantifier("forall"),
    Exists: _quantifier("exists"),
    When: lambda e: f"(when {render(e.cond)} {render(e.effect)})",
    Increase: lambda e: f"(increase (total-cost) {e.amount})",
}


def _head_and_parts(e: _Compound) -> tuple[str, list[Condition]]:
    """A connective's first line (without the parenthesis) and the
    conditions that go one a line below it."""
    if isinstance(e, (And, Or)):
        return ("and" if isinstance(e, And) else "or"), list(e.args)
    if isinstance(e, Not):
        return "not", [e.arg]
    if isinstance(e, (Forall, Exists)):
        return f"{'forall' if isinstance(e, Forall) else 'exists'} ({' '.join(e.vars)})", [e.body]
    if isinstance(e, Imply):
        return "imply", [e.cond, e.then]
    return "when", [e.cond, e.effect]


def pretty(e: Condition, indent: int = 0, width: int = WIDTH) -> str:
    """``e`` on one line if it fits, else a connective's parts one a line."""
    flat = render(e)
    if len(flat) + indent <= width or isinstance(e, (Atom, Eq, Increase)):
        return flat
    head, parts = _head_and_parts(e)
    pad = " " * (indent + 2)
    inner = "\n".join(pad + pretty(x, indent + 2, width) for x in parts)
    return f"({head}\n{inner})"


# -- requirements ----------------------------------------------------------------

def _goal_requirements(e: Condition, req: set[str]) -> None:
    if isinstance(e, Not):
        inner = e.arg
        if is_literal(inner):
            req.add(":equality" if isinstance(inner, Eq) else ":negative-preconditions")
        else:
            req.add(":disjunctive-preconditions")
            _goal_requirements(inner, req)
    elif isinstance(e, (And, Or, Imply)):
        if not isinstance(e, And):
            req.add(":disjunctive-preconditions")
        for x in (e.args if not isinstance(e, Imply) else (e.cond, e.then)):
            _goal_requirements(x, req)
    elif isinstance(e, (Exists, Forall)):
        req.add(":existential-preconditions" if isinstance(e, Exists) else ":universal-preconditions")
        _goal_requirements(e.body, req)
    elif isinstance(e, Eq):
        req.add(":equality")


def _effect_requirements(e: Condition, req: set[str]) -> None:
    if isinstance(e, And):
        for x in e.args:
            _effect_requirements(x, req)
    elif isinstance(e, Forall):
        req.add(":conditional-effects")
        _effect_requirements(e.body, req)
    elif isinstance(e, When):
        req.add(":conditional-effects")
        _goal_requirements(e.cond, req)
        _effect_requirements(e.effect, req)


# -- the domain and the problem ----------------------------------------------------

@dataclass
class Domain:
    name: str
    grammar_name: str
    constants: list[str]
    predicates: list[Atom]     # each predicate over its parameters
    actions: list[Action]
    goal: Condition            # read for the requirements
    action_costs: bool
    scale: int


@dataclass
class Problem:
    domain: str
    objects: list[str]
    init: list[Atom]
    goal: Condition
    action_costs: bool


def _conditions(a: Action, d: Domain) -> tuple[Condition, Condition]:
    """An action's precondition and effect, its cost included."""
    eff = list(a.eff)
    if d.action_costs and a.cost:
        eff.append(Increase(round(a.cost * d.scale)))
    return conj(a.pre) if a.pre else TRUE, conj(eff) if eff else TRUE


def requirements(d: Domain) -> list[str]:
    """The requirements the actions and the goal use."""
    req = {":strips"}
    for a in d.actions:
        pre, eff = _conditions(a, d)
        _goal_requirements(pre, req)
        _effect_requirements(eff, req)
    _goal_requirements(d.goal, req)
    if d.action_costs:
        req.add(":action-costs")
    return sorted(req, key=_REQ_ORDER.index)


def _action_text(a: Action, d: Domain) -> str:
    pre, eff = _conditions(a, d)
    return (f"  (:action {a.name}\n"
            f"    :parameters ({' '.join(pv for _, pv in a.params)})\n"
            f"    :precondition {pretty(pre, 4)}\n"
            f"    :effect {pretty(eff, 4)})")


def domain_text(d: Domain) -> str:
    lines = [f"; AGM grammar '{d.grammar_name}' compiled by agm.pddl", f"(define (domain {d.name})",
             f"  (:requirements {' '.join(requirements(d))})"]
    if d.constants:
        lines.append(f"  (:constants {' '.join(d.constants)})")
    lines.append("  (:predicates\n    " + "\n    ".join(render(p) for p in d.predicates) + ")")
    if d.action_costs:
        lines.append("  (:functions (total-cost))")
    lines += [_action_text(a, d) for a in d.actions]
    lines.append(")")
    return "\n".join(lines) + "\n"


def problem_text(p: Problem) -> str:
    init = [render(a) for a in p.init] + (["(= (total-cost) 0)"] if p.action_costs else [])
    lines = [f"(define (problem {p.domain}-mission)", f"  (:domain {p.domain})"]
    if p.objects:
        lines.append(f"  (:objects {' '.join(p.objects)})")
    lines.append("  (:init\n    " + "\n    ".join(init) + ")")
    lines.append(f"  (:goal {pretty(p.goal, 2)})")
    if p.action_costs:
        lines.append("  (:metric minimize (total-cost))")
    lines.append(")")
    return "\n".join(lines) + "\n"
