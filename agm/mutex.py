"""Relaxed actions that can never apply: their preconditions are mutually exclusive.

The delete relaxation keeps a retyped symbol's old type.  In the paper's
grammar that lets the relaxed plan measure three walls and then "close the
room" on the first wall as if it were still unmeasured, three steps short in
every room.  Where the symbol is one of a kind, that cannot happen:

- a *singleton* label stands for at most one symbol: a constant, or the
  symbols of a rule grounding that can fire once (it needs a link between two
  constants absent and adds it, and nothing deletes it);
- if T1 cannot be reached again from T2 by retypes, then once a singleton
  ``L`` has had type T2 it never has type T1 again;
- so "L is a T1" is exclusive with every fact ``q`` that has "L is a T2" as a
  landmark (every relaxed way from the start to ``q`` makes L a T2 first).

An action needing both is dead in every state reachable from the start;
dropping it keeps the relaxation a relaxation, so hmax and LM-cut stay
admissible, and they see the whole chain of walls.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from typing import TYPE_CHECKING

from .counting import retype_closure

if TYPE_CHECKING:
    from .heuristic import Fact, RelaxedHeuristic
    from .lmcut import Action


def landmarks(actions: Sequence[Action], n_facts: int, start: set[int]) -> list[int]:
    """For each fact, a bit set of the facts every relaxed plan from ``start``
    reaching it reaches (itself included; -1, "every fact", if unreachable)."""
    every = -1
    lm = [every] * n_facts
    for f in start:
        lm[f] = 1 << f
    changed = True
    while changed:
        changed = False
        for pre, add, _ in actions:
            acc = 0
            for p in pre:
                if lm[p] == every:
                    break
                acc |= lm[p]
            else:
                for e in add:
                    new = (acc | (1 << e)) if lm[e] == every else lm[e] & (acc | (1 << e))
                    if new != lm[e]:
                        lm[e] = new
                        changed = True
    return lm


def dead_actions(h: RelaxedHeuristic, start: set[int]) -> set[int]:
    """Indices of ``h.actions`` whose preconditions no reachable state holds together."""
    actions = h.actions
    # Only the facts some action needs or adds matter (a big world's rooms do not).
    used = sorted({f for pre, add, _ in actions for f in (*pre, *add)})
    local = {f: i for i, f in enumerate(used)}
    names = {i: k for k, i in h.fact_id.items() if i in local}
    up = retype_closure(h.grammar)
    # Singleton labels: constants, and what a once-only grounding creates.
    adders: dict[int, int] = defaultdict(int)
    for _, add, _ in actions:
        for e in add:
            adders[e] += 1
    creators: dict[str, list[int]] = defaultdict(list)
    for ai, made in h.created_by.items():
        for lb, _ in made:
            creators[lb].append(ai)
    singletons = {f"#{c}" for c in h.consts}
    for lb, ais in creators.items():
        if len(ais) == 1 and _fires_once(actions[ais[0]], names, adders):
            singletons.add(lb)
    # Type facts of singletons, by label.
    types_of: dict[str, list[tuple[str, int]]] = defaultdict(list)
    for f, k in names.items():
        if k[0] == "T" and k[1] in singletons:
            types_of[k[1]].append((k[2], local[f]))
    if not any(len(v) > 1 for v in types_of.values()):
        return set()
    compact = [([local[p] for p in pre], [local[e] for e in add], c) for pre, add, c in actions]
    lm = landmarks(compact, len(used), {local[f] for f in start if f in local})
    # exclusive[p]: the facts that cannot hold with p (a singleton's old type).
    pairs = [(p, q2) for ts in types_of.values() for t1, p in ts for t2, q2 in ts
             if t2 != t1 and t1 not in up.get(t2, {t2})]
    wanted = 0
    for _, q2 in pairs:
        wanted |= 1 << q2
    holders: dict[int, int] = defaultdict(int)  # bit of q2 -> the facts whose landmarks hold q2
    for q, marks in enumerate(lm):
        if marks != -1 and (m := marks & wanted):
            while m:
                b = m & -m
                holders[b] |= 1 << q
                m ^= b
    exclusive: dict[int, int] = defaultdict(int)
    for p, q2 in pairs:
        if held := holders.get(1 << q2, 0):
            exclusive[p] |= held
    if not exclusive:
        return set()
    dead = set()
    for ai, (pre, _, _) in enumerate(compact):
        mask = 0
        for p in pre:
            mask |= 1 << p
        if any(exclusive.get(p, 0) & mask for p in pre):
            dead.add(ai)
    return dead


def _fires_once(action: Action, names: dict[int, Fact], adders: dict[int, int]) -> bool:
    """It needs a link between constants absent, adds that link, and nothing deletes it."""
    pre, add, _ = action
    added = {names[e] for e in add}
    for p in pre:
        k = names[p]
        if k[0] == "N" and ("L", k[1], k[2], k[3]) in added and adders[p] == 0:
            return True
    return False
