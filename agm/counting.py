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
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

from .grammar import Grammar, Rule

if TYPE_CHECKING:
    from .heuristic import Fact, Ground, RelaxedHeuristic
    from .state import Origin, State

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
                 created: dict[int, list[tuple[str, str]]], retyped: dict[int, list[tuple[str, str, str]]],
                 linked: dict[int, list[tuple[str, str]]], retype_links: dict[int, dict[str, set[str]]]):
        """``goal_actions``: (action index, grounding) of the mission's actions;
        ``created``: action -> (label, type) it creates; ``retyped``: action ->
        (label, old type, new type) of identity-labelled symbols it retypes;
        ``linked``: action -> (label, link kind) of the links between a constant
        and an identity-labelled symbol it adds; ``retype_links``: action -> for
        each label it retypes, the kinds of links to constants the retyped symbol
        needs (kinds: ``link_kind``)."""
        self.up = up = retype_closure(h.grammar)   # (h itself is not kept: it holds these counts)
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
        # The actions that advance each chain, and what a chain's j-th copy needs
        # besides its own (j-1)-th fact: j symbols (ALL), and j links where every
        # retype into the counted types needs a link to a constant (never deleted).
        advancers: dict[Chain, list[int]] = {}
        needs: dict[Chain, list[Chain]] = defaultdict(list)
        for c in list(demand):
            lb, t = c
            if t == ALL:
                continue
            advancers[c] = [ai for ai, moves in retyped.items()
                            if any(m[0] == lb and m[2] in up[t] and m[1] not in up[t] for m in moves)]
            kinds = set.intersection(*(retype_links.get(ai, {}).get(lb, set()) for ai in advancers[c])) \
                if advancers[c] else set()
            for kind in sorted(kinds):
                link = (lb, kind)
                demand[link] = max(demand.get(link, 0), demand[c])
                needs[c].append(link)
                advancers[link] = [ai for ai, ls in linked.items() if (lb, kind) in ls]
        for lb in {lb for lb, _ in demand}:
            if len(creators[lb]) == 1:
                demand[(lb, ALL)] = max([k for (l2, _), k in demand.items() if l2 == lb])
        for c in list(demand):
            lb, t = c
            if t == ALL:
                advancers[c] = creators[lb]
            elif (lb, ALL) in demand:
                needs[c].append((lb, ALL))
        # No action may advance two chains (its copies would pay twice for one step).
        advancing: dict[int, list[Chain]] = defaultdict(list)
        for c, ais in advancers.items():
            for ai in ais:
                advancing[ai].append(c)
        for cs in advancing.values():
            if len(cs) > 1:
                for c in cs:
                    demand.pop(c, None)
        self.chains = demand
        fact = h.intern
        for ai, c, k in goal_needs:
            if c in demand:
                h.actions[ai][0].append(fact(("C", c[0], c[1], k)))
        for c, ais in advancers.items():
            if c not in demand:
                continue
            lb, t = c
            for ai in ais:
                pre, add, cost = h.actions[ai]
                for j in range(1, demand[c] + 1):
                    need = [fact(("C", lb, t, j - 1))] if j > 1 else []
                    need += [fact(("C", n[0], n[1], j)) for n in needs[c] if n in demand and j <= demand[n]]
                    h.actions.append((sorted({*pre, *need}), sorted({*add, fact(("C", lb, t, j))}), cost))
                    h.grounding_of[len(h.actions) - 1] = h.grounding_of[ai]
        self.by_label: dict[str, list[str]] = defaultdict(list)
        for lb, t in demand:
            self.by_label[lb].append(t)

    def index(self, fact_id: Mapping[Fact, int]) -> None:
        """Fact ids of the chains' facts that an estimate uses (after relevance)."""
        self.fid: dict[tuple[str, str, int], int] = {(f[1], f[2], f[3]): i for f, i in fact_id.items()
                                                     if f[0] == "C"}

    def facts(self, state: State, label: Callable[[Origin], str]) -> list[int]:
        """The count facts that hold in ``state``, its symbols labelled by ``label`` (the
        heuristic's ``origin_label``)."""
        if not self.by_label or not state.origin:
            return []
        up = self.up
        tally: Counter[tuple[str, str]] = Counter()
        by_label = self.by_label
        types, links = state.types, state.links
        for i, o in state.origin.items():
            lb = label(o)
            chains = by_label.get(lb)
            if chains is None:
                continue
            t = types[i]
            for kind in chains:
                if kind == ALL or (t in up[kind] if kind in up else _has_link(links, i, kind)):
                    tally[(lb, kind)] += 1
        out = []
        fid = self.fid
        for (lb, kind), n in tally.items():
            for j in range(1, n + 1):
                f = fid.get((lb, kind, j))
                if f is not None:
                    out.append(f)
        return out


def link_kind(const: str, label: str, incoming: bool) -> str:
    """A link between a symbol and constant ``const`` (``#7``), as a chain kind."""
    return f"{const} -{label}->" if incoming else f"-{label}-> {const}"


def _has_link(links: frozenset[tuple[int, int, str]], i: int, kind: str) -> bool:
    if kind[0] == "#":
        c, lab = kind.split(" ")[0], kind.split(" ")[1]
        return (int(c[1:]), i, lab[1:-2]) in links
    lab, c = kind.split(" ")
    return (i, int(c[1:]), lab[1:-2]) in links
