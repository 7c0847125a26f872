"""Instance counts for the relaxed task: a mission asking for three tables
needs three tables made, not one.

The relaxation labels every symbol a rule creates by its origin, so all the
tables found in one room share a label and the delete relaxation reaches the
mission's three tables with one.  Here each label ``L`` that the mission maps
``k`` >= 2 of its variables to gets count facts ("C", L, T, j): at least ``j``
symbols of ``L`` have type ``T`` or one a retype can lead to from ``T``
(``up[T]``); "*" counts every symbol of ``L``.  Without symbol deletion or
effect formulas these counts only grow along a plan, so they are ordinary
monotone facts of the relaxation:

- the j-th creation of ``L`` is a copy of its creating action that needs
  (L, *, j-1) and adds (L, *, j) (a label with one creating action only, so
  that all the labels it creates are created together);
- the j-th retype of a symbol of ``L`` into ``T``'s counted types (from a type
  outside them) is a copy of that retype that needs (L, *, j) and (L, T, j-1)
  and adds (L, T, j);
- the mission's action needs (L, T, k).

Every copy keeps its action's preconditions and effects, and no action
advances two chains (where one would, those chains are dropped), so a
concrete plan maps to a relaxed one of the same cost: h stays admissible.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Mapping
from typing import TYPE_CHECKING

from .grammar import Grammar, Rule

if TYPE_CHECKING:
    from .heuristic import Fact, Ground, RelaxedHeuristic
    from .state import State

ALL = "*"
Chain = tuple[str, str]  # (label, counted type or ALL)


def retype_closure(grammar: Grammar) -> dict[str, set[str]]:
    """For each type, the types a symbol of it can reach by retypes (itself included)."""
    th = grammar.types
    step: dict[str, set[str]] = defaultdict(set)
    for r in grammar.rules.values():
        if isinstance(r, Rule):
            for n, new in r.retyped.items():
                for old in th.descendants(r.lhs.nodes[n].type):
                    step[old].add(new)
    up: dict[str, set[str]] = {}
    for t in th.parents:
        seen, todo = {t}, [t]
        while todo:
            for nxt in step.get(todo.pop(), ()):
                if nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
        up[t] = seen
    return up


def applies(grammar: Grammar) -> bool:
    """Counts only grow where no rule deletes symbols and no effect formula may retype or delete."""
    return all(not r.deleted and r.effect is None for r in grammar.rules.values() if isinstance(r, Rule))


class InstanceCounts:
    """The count chains of one relaxed task, and their facts in a state."""

    def __init__(self, h: RelaxedHeuristic, goal_actions: list[tuple[int, dict[str, Ground]]],
                 created: dict[int, list[tuple[str, str]]], retyped: dict[int, list[tuple[str, str, str]]]):
        """``goal_actions``: (action index, grounding) of the mission's actions;
        ``created``: action -> (label, type) it creates; ``retyped``: action ->
        (label, old type, new type) of identity-labelled symbols it retypes."""
        self.h = h
        self.up = up = retype_closure(h.grammar)
        creators: dict[str, list[int]] = defaultdict(list)
        born: dict[str, str] = {}
        for ai, labels in created.items():
            for lb, t in labels:
                creators[lb].append(ai)
                born[lb] = t
        # Demands: the most variables the mission maps to one (label, type).
        demand: dict[Chain, int] = {}
        goal_needs: list[tuple[int, Chain, int]] = []
        for ai, sigma in goal_actions:
            for (lb, t), k in Counter(g for g in sigma.values() if g[0].startswith("@")).items():
                if k >= 2 and lb in born:
                    c: Chain = (lb, ALL if born[lb] in up.get(t, {t}) else t)
                    demand[c] = max(demand.get(c, 0), k)
                    goal_needs.append((ai, c, k))
        # Which actions advance each chain; an action advancing two drops both.
        advancing: dict[int, set[Chain]] = defaultdict(set)
        for c in list(demand):
            lb, t = c
            if t == ALL:
                if len(creators[lb]) != 1:
                    del demand[c]
                    continue
                advancing[creators[lb][0]].add(c)
            else:
                for ai, moves in retyped.items():
                    if any(m[0] == lb and m[2] in up[t] and m[1] not in up[t] for m in moves):
                        advancing[ai].add(c)
        for cs in advancing.values():
            if len(cs) > 1:
                for c in cs:
                    demand.pop(c, None)
        # A retype chain's copies need that many symbols: count those too.
        for lb, t in list(demand):
            if (t != ALL and len(creators[lb]) == 1 and (lb, ALL) not in demand
                    and not advancing.get(creators[lb][0])):
                demand[(lb, ALL)] = demand[(lb, t)]
                advancing[creators[lb][0]].add((lb, ALL))
        self.chains = demand
        fact = h._fact
        for ai, c, k in goal_needs:
            if c in demand:
                h.actions[ai][0].append(fact(("C", c[0], c[1], k)))
        for ai, cs in advancing.items():
            if len(cs) != 1:
                continue
            (c,) = cs
            if c not in demand:
                continue
            pre, add, cost = h.actions[ai]
            lb, t = c
            for j in range(1, demand[c] + 1):
                need = [fact(("C", lb, t, j - 1))] if j > 1 else []
                if t != ALL and (lb, ALL) in demand and j <= demand[(lb, ALL)]:
                    need.append(fact(("C", lb, ALL, j)))
                h.actions.append((sorted({*pre, *need}), sorted({*add, fact(("C", lb, t, j))}), cost))
                h._grounding_of[len(h.actions) - 1] = h._grounding_of[ai]
        self.by_label: dict[str, list[tuple[str, int]]] = defaultdict(list)
        for (lb, t), k in demand.items():
            self.by_label[lb].append((t, k))

    def index(self, fact_id: Mapping[Fact, int]) -> None:
        """Fact ids of the chains' facts that an estimate uses (after relevance)."""
        self.fid: dict[tuple[str, str, int], int] = {(f[1], f[2], f[3]): i for f, i in fact_id.items()
                                                     if f[0] == "C"}

    def facts(self, state: State) -> list[int]:
        """The count facts that hold in ``state``."""
        if not self.by_label or not state.origin:
            return []
        label, up = self.h._origin_label, self.up
        tally: Counter[tuple[str, str]] = Counter()
        by_label = self.by_label
        types = state.types
        for i, o in state.origin.items():
            lb = label(o)
            chains = by_label.get(lb)
            if chains is None:
                continue
            t = types[i]
            for ct, _ in chains:
                if ct == ALL or t in up[ct]:
                    tally[(lb, ct)] += 1
        out = []
        fid = self.fid
        for (lb, ct), n in tally.items():
            for j in range(1, n + 1):
                f = fid.get((lb, ct, j))
                if f is not None:
                    out.append(f)
        return out
