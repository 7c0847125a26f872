"""LM-cut (Helmert & Domshlak 2009): an admissible heuristic much stronger
than hmax, for the optimal search.

It works on a delete-relaxed task given as actions ``(pre, add, cost)`` over
integer facts.  Repeatedly: compute hmax; build the justification graph (each
action's costliest precondition to its effects); cut the actions that enter the
goal's zero-cost zone from the start's side; add the cheapest cut cost to the
estimate and subtract it from every action in the cut.  The sum of the cuts is
a lower bound on the relaxed (hence real) optimal cost.
"""

from __future__ import annotations

import heapq
from collections.abc import Collection, Sequence
from math import inf

# A relaxed action: (preconditions, add effects, cost), facts as integers.
Action = tuple[list[int], list[int], float]


def adders_of(actions: Sequence[Action], n_facts: int) -> list[list[int]]:
    """For each fact, the actions that add it (computed once per task)."""
    out: list[list[int]] = [[] for _ in range(n_facts)]
    for ai, (_, add, _) in enumerate(actions):
        for e in add:
            out[e].append(ai)
    return out


def lmcut(actions: list[Action], pre_of: list[list[int]], adders: list[list[int]],
          facts: Collection[int], goal: int, free: list[int]) -> float:
    """LM-cut value of the state whose true facts are ``facts``."""
    cost = [a[2] for a in actions]
    adds = [a[1] for a in actions]
    total = 0.0
    n_facts = len(pre_of)
    starters = list(free)
    for _ in range(len(actions) + 1):
        hmax, pcf = _hmax(actions, pre_of, facts, free, cost, n_facts)
        hg = hmax[goal]
        if hg == inf:
            return inf
        if hg == 0:
            return total
        # Goal zone: facts from which the goal is reached through zero-cost
        # justification edges (an action's pcf -> each of its effects).
        zone = bytearray(n_facts)
        zone[goal] = 1
        todo = [goal]
        while todo:
            for ai in adders[todo.pop()]:
                if cost[ai] == 0:
                    p = pcf[ai]
                    if p is not None and p >= 0 and not zone[p]:
                        zone[p] = 1
                        todo.append(p)
        # Facts reachable from the start without entering the zone; the cut is
        # the actions from there into the zone.
        reached = bytearray(n_facts)
        fired = bytearray(len(actions))
        stack: list[int] = []
        for f in facts:
            if not zone[f] and not reached[f]:
                reached[f] = 1
                stack.append(f)
        cut: list[int] = []

        def fire(ai: int) -> None:
            fired[ai] = 1
            into = False
            for e in adds[ai]:
                if zone[e]:
                    into = True
                elif not reached[e]:
                    reached[e] = 1
                    stack.append(e)
            if into:
                cut.append(ai)

        for ai in starters:
            if pcf[ai] == -1 and not fired[ai]:
                fire(ai)
        while stack:
            f = stack.pop()
            for ai in pre_of[f]:
                if pcf[ai] == f and not fired[ai]:
                    fire(ai)
        if not cut:
            return total  # cannot happen with hmax(goal) > 0; be safe
        m = min(cost[ai] for ai in cut)
        if m <= 0:
            return total
        total += m
        for ai in cut:
            cost[ai] -= m
    return total


def _hmax(actions: list[Action], pre_of: list[list[int]], facts: Collection[int], free: list[int],
          cost: list[float], n_facts: int) -> tuple[list[float], list[int | None]]:
    """hmax values of all facts and each action's precondition choice
    (-1: no precondition; None: unreachable)."""
    h = [inf] * n_facts
    pcf: list[int | None] = [None] * len(actions)
    unsat = [len(a[0]) for a in actions]
    best = [-1.0] * len(actions)
    heap = [(0.0, f) for f in facts]
    for f in facts:
        h[f] = 0.0
    heapq.heapify(heap)
    push, pop = heapq.heappush, heapq.heappop
    for ai in free:
        pcf[ai] = -1
        c = cost[ai]
        for e in actions[ai][1]:
            if c < h[e]:
                h[e] = c
                push(heap, (c, e))
    done = bytearray(n_facts)
    while heap:
        c, f = pop(heap)
        if done[f]:
            continue
        done[f] = 1
        for ai in pre_of[f]:
            unsat[ai] -= 1
            if c >= best[ai]:
                best[ai] = c
                pcf[ai] = f
            if unsat[ai] == 0:
                c2 = c + cost[ai]
                for e in actions[ai][1]:
                    if c2 < h[e]:
                        h[e] = c2
                        push(heap, (c2, e))
    for ai in range(len(actions)):
        if unsat[ai] > 0:
            pcf[ai] = None
    return h, pcf
