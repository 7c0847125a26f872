"""The object pool: spare objects for the symbols created during planning.

Symbols created during planning need objects that exist from the start, so
each creating rule ``R`` gets its own pool: ``n`` *instances*, an instance
being one object per node ``R`` creates (``R-k-VAR``, k = 1..n).  The static
``(pool-slot-R ?v1 .. ?vm)`` groups an instance's objects, the static
``(pool-succ-R ?a ?b)`` orders the instances, and ``(pool-free-R ?v1)`` marks
the first unused one.  ``R`` takes that instance and moves the pointer on
(``(forall (?n) (when (pool-succ-R ?v1 ?n) (pool-free-R ?n)))``, which Fast
Downward grounds to a plain effect because ``pool-succ-R`` is static).  So the
pool adds no symmetric states (a rule's instances are used in order), rules
that create nothing get no pool parameter at all, and because an object can
only ever be what its rule makes of it, Fast Downward's grounding stays small
(a single shared chain of objects, the original AGM's firstunknown /
unknownorder scheme, makes every pool object a candidate for every created
role and made the HRI grammars' translation time out).  Created symbols get
their ids when the plan is mapped back, in the order the plan creates them:
the world's largest id + 1, + 2, ..., as in the native engine.  ``pool`` (the
number reported) is the total number of pool objects.

The default sizes are the relaxed estimate (``agm.pddl.relaxed``);
``compile_pddl(..., pool=N)`` gives every creating rule N instances,
``pool={rule: n}`` sets them one by one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import pairwise

from ..grammar import Grammar, Rule
from .conditions import Atom, Condition, Forall, Not, When
from .names import Names, sanitise
from .select import plain_rule


@dataclass(frozen=True)
class PoolNames:
    """A creating rule's pool predicates and the stem of its objects' names."""
    free: str
    slot: str
    succ: str
    objects: str


def name_pools(plain: list[Rule], predicates: Names) -> dict[str, PoolNames]:
    objects = Names()
    out = {}
    for r in plain:
        if r.created:
            base = sanitise(r.name)
            free, slot, succ = (predicates.get(("P", k, r.name), f"pool-{k}-{base}", raw=True)
                                for k in ("free", "slot", "succ"))
            out[r.name] = PoolNames(free, slot, succ, objects.get(r.name, r.name))
    return out


def instances(pool: int | dict[str, int] | None, estimate: dict[str, int],
              creating: dict[str, int]) -> dict[str, int]:
    """Instances per creating rule: the estimate, ``pool`` for each, or ``pool[rule]``."""
    if pool is None:
        out = dict(estimate)
    elif isinstance(pool, int):
        out = {name: pool for name in creating}
    else:
        out = {name: int(pool.get(name, 0)) for name in creating}
    if any(n < 0 for n in out.values()):
        raise ValueError("pool sizes must be >= 0")
    return {name: out.get(name, 0) for name in creating}


def take_instance(names: PoolNames, created: list[str]) -> tuple[list[Condition], list[Condition]]:
    """Precondition and effects by which a rule takes its next free instance
    for its created parameters ``created``."""
    first = created[0]
    pre: list[Condition] = [Atom(names.free, (first,))]
    if len(created) > 1:
        pre.append(Atom(names.slot, tuple(created)))
    eff: list[Condition] = [Not(Atom(names.free, (first,))),
           Forall(("?pool-next",), When(Atom(names.succ, (first, "?pool-next")), Atom(names.free, ("?pool-next",))))]
    return pre, eff


def declarations(creating: dict[str, int], pools: dict[str, PoolNames]) -> list[Atom]:
    """The pool predicates, as atoms over their parameters."""
    out = []
    for name, n in creating.items():
        p = pools[name]
        out.append(Atom(p.free, ("?p",)))
        if n > 1:
            out.append(Atom(p.slot, tuple(f"?p{i + 1}" for i in range(n))))
        out.append(Atom(p.succ, ("?p", "?q")))
    return out


@dataclass
class PoolObjects:
    objects: list[str] = field(default_factory=list)
    init: list[Atom] = field(default_factory=list)


def pool_objects(grammar: Grammar, pools: dict[str, PoolNames], sizes: dict[str, int]) -> PoolObjects:
    """Each rule's instances and the static facts that chain them."""
    out = PoolObjects()
    for name, n in sizes.items():
        p = pools[name]
        vn = Names()
        cvars = [vn.get(v, v) for v in plain_rule(grammar, name).created]
        firsts = []
        for k in range(1, n + 1):
            inst = [f"{p.objects}-{k}-{v}" for v in cvars]
            out.objects += inst
            firsts.append(inst[0])
            if len(inst) > 1:
                out.init.append(Atom(p.slot, tuple(inst)))
        if firsts:
            out.init.append(Atom(p.free, (firsts[0],)))
            out.init += [Atom(p.succ, (a, b)) for a, b in pairwise(firsts)]
    return out
