"""Compile a grammar, a world and a mission to PDDL (domain + problem).

The export is the baseline the native planner is judged against, so it is
meant to be the encoding a PDDL expert would write, and it follows exactly the
rewriting semantics of ``agm.rewrite`` (one action per plan step, the same
costs, the same symbol ids once mapped back by ``agm.fastdownward``).

Encoding
--------
* **Symbols** are PDDL objects: world symbol ``N`` is ``sN`` (world symbols
  of types no pattern reads are left out); symbols created during planning
  come from per-rule pools of spare objects (below).
* **Types** are predicates, not PDDL types, because rules retype symbols:
  ``(is-T ?x)`` holds when ``T`` is the symbol's concrete type or one of its
  ancestors, so a rule node of type ``T`` (precondition ``(is-T ?x)``) matches
  ``T`` and every subtype.  Retyping to ``B`` deletes the ``is-`` predicates
  the old type can have that ``B`` lacks and adds ``B``'s ancestors.  Only
  types some pattern, quantifier or mission reads get a predicate.
* **Links** are binary predicates ``(link-LABEL ?src ?dst)``; the prefixes keep
  labels, types and internal predicates apart.  Names are lower-cased (PDDL is
  case-insensitive) and sanitised, clashes get a ``_2`` suffix.
* **Matching is injective**: ``(not (= ?a ?b))`` is emitted only for pairs of
  parameters whose types can overlap (share a descendant).
* A **negated LHS link** is a negative precondition; what a **negated RHS
  link** does comes from ``Rule.links_created`` / ``links_deleted``
  (``agm.grammar.Semantics``: created, as the original, or absent afterwards).
* **Deleting** a symbol deletes every ``is-`` predicate it can have and, with
  one universal effect, every link touching it.  Every parameter and every
  quantified variable requires an ``is-`` predicate, so a deleted object is
  never matched again: no ``alive`` predicate is needed.
* **effect{}** formulas become (universally quantified) conditional effects,
  conditions read in the state before the rule exactly like the native engine.
  Three details keep the result identical to ``CompiledRule.apply``: additions
  that may touch a symbol deleted by the rule are guarded by ``(not (= ..))``;
  additions to a constant symbol (``(l x 5)``) are guarded by ``(alive s5)``
  when rules delete symbols (the engine drops atoms on symbols that are gone);
  because the engine applies effect deletions *after* the RHS's link
  creation (whereas in PDDL an add beats a delete), an RHS link that the
  effect may delete is added under the negation of the deleting condition;
  and, as the original applies an effect's literals in order, an effect
  addition that a later deletion may cancel gets the same guard (unless the
  grammar chose ``effect_order = deletes_first``: PDDL's own reading).  An
  effect ``forall`` ranges over the symbols after the rewrite: its variable's
  type condition also admits the symbols the rule creates or retypes into the
  type, and leaves out those it deletes or retypes away.  ``retype`` in an
  effect is not exported (``UnsupportedFeature``).
* **precondition{}** formulas become PDDL goal descriptions (``or``,
  ``exists``, ``forall`` via ``imply``).  A universal quantifier in a
  precondition makes Fast Downward create axioms (see ``agm.fastdownward``
  for the search configuration that is then used).
* **Costs**: ``rule.plan_cost`` (cost / success).  When every action costs the
  same the task is unit-cost (no ``:action-costs``).  Otherwise costs are
  ``(increase (total-cost) N)`` with integers: all costs are multiplied by
  ``cost_scale``, the least common multiple of their denominators (exact for
  rational costs whose denominators' lcm is at most 10**6; beyond that costs
  are rounded to multiples of 1e-6).  Costs reported back are recomputed
  exactly from the mapped plan.
* **dormant / activates**: ``(activated-R)``; a dormant rule no compiled rule
  activates is left out.  Passive rules are left out (only active rules
  plan).  Hierarchical rules are ordinary actions.
* **Combo rules** are compiled as a locked sequence of actions: ``begin-C``
  (the combo's cost) takes the ``(idle)`` lock, one action per part (and a
  ``skip`` action per optional part) in order, each part action bound to the
  ``where:`` equivalence classes through ``(C-bind-I ?x)`` predicates, then
  ``end-C`` (only if some part was applied) releases the lock.  Every other
  action and the goal need ``(idle)``, so a combo is one indivisible step and
  maps back to one ``Step``.  As in ``agm.rewrite``, the parts' own
  ``dormant`` flags are not checked inside a combo, the parts' ``activates``
  apply, and the combo's own ``activates`` applies at ``end-C``.
* **Missions**: numeric ids are constants (world objects; a missing one raises
  ``agm.mission.MissionError``).  A mission with variables (or with a
  precondition that is not a conjunction of literals) becomes the zero-cost
  action ``achieve-mission`` whose parameters are the variables and whose
  precondition is the mission pattern (types, injectivity, links, negated
  links, precondition); the goal is ``(mission-achieved)``.  No ``exists``
  goal, so optimal search needs no axioms.  Otherwise the goal is the
  conjunction itself.

Object pool
-----------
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

Default pool, "no larger than the mission can need" (``estimate_pool``):

1. Delete-relaxed reachability over a type-level abstraction of states: facts
   "some symbol of concrete type t", "some link t1 -label-> t2", "rule R
   activated"; a rule applies when each LHS node has a reachable type among
   its type's descendants and each positive LHS link a reachable link fact;
   retyping copies link facts to the new type; negated links, preconditions
   and effect conditions are ignored.  Each fact gets its h_max cost and its
   cheapest producer (h_max rather than h_add, which counts shared supports
   many times and so prefers the wrong achievers).  If a mission node type or
   link is unreachable, the task is unsolvable whatever the pool.
2. A relaxed plan, backwards from the mission along each goal's cheapest
   producer.  A type goal asks for k distinct symbols of a type: k is the
   number of mission nodes (or, for a rule's preconditions, LHS nodes) of that
   type, less the world's symbols of a compatible type.  A retyping producer
   passes the count on to the type it retypes from; a creating producer fires
   ceil(k / symbols of that type it creates per firing) times.
3. Each creating rule of the relaxed plan gets as many instances as its
   largest number of firings; other creating rules get none.

For the mug mission this is lookFirstWall x1 (4 walls), detectObstacle x1 and
detectObjectInTable x1: 6 objects.  The estimate can be too small;
``agm.fastdownward.solve`` then doubles every rule's pool while Fast Downward
reports the pool-limited task unsolvable (see there).  ``compile_pddl(...,
pool=N)`` gives every creating rule N instances, ``pool={rule: n}`` sets them
one by one.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from fractions import Fraction

from . import formula as F
from .grammar import ComboRule, Grammar, Mission, Rule, is_int
from .model import WorldModel
from .mission import Goal  # raises agm.mission.MissionError for a bad mission
from .plans import Step
from .state import State

__all__ = ["UnsupportedFeature", "PddlTask", "compile_pddl", "estimate_pool"]


class UnsupportedFeature(ValueError):
    """The grammar uses something this compiler cannot express in PDDL."""


# -- s-expressions -------------------------------------------------------------
# PDDL is built as nested tuples of strings and rendered at the end.

def _and(items) -> tuple:
    flat = []
    for it in items:
        if isinstance(it, tuple) and it and it[0] == "and":
            flat.extend(it[1:])
        else:
            flat.append(it)
    flat = list(dict.fromkeys(flat))
    return flat[0] if len(flat) == 1 else ("and", *flat)


def _or(items) -> tuple:
    items = list(dict.fromkeys(items))
    if any(i == ("and",) for i in items):
        return ("and",)
    return items[0] if len(items) == 1 else ("or", *items)


def _not(e) -> tuple:
    if isinstance(e, tuple) and e and e[0] == "not":
        return e[1]
    return ("not", e)


def _render(e) -> str:
    if isinstance(e, str):
        return e
    return "(" + " ".join(_render(x) for x in e) + ")"


def _pretty(e, indent: int = 0, width: int = 100) -> str:
    flat = _render(e)
    if isinstance(e, str) or len(flat) + indent <= width or e[0] not in ("and", "or", "forall", "exists", "when",
                                                                         "imply", "not"):
        return flat
    pad = " " * (indent + 2)
    head = e[0]
    rest = list(e[1:])
    if head in ("forall", "exists"):
        first = f"({head} {_render(rest[0])}"
        rest = rest[1:]
    else:
        first = f"({head}"
    inner = "\n".join(pad + _pretty(x, indent + 2, width) for x in rest)
    return f"{first}\n{inner})"


def _subst(e, mapping: dict[str, str]):
    if isinstance(e, str):
        return mapping.get(e, e)
    return tuple(_subst(x, mapping) for x in e)


def _is_literal(e) -> bool:
    if isinstance(e, tuple) and e and e[0] == "not":
        e = e[1]
    return isinstance(e, tuple) and e[0] not in ("and", "or", "not", "imply", "forall", "exists", "when")


TRUE, FALSE = ("and",), ("or",)


def _simplify(e, true: set, false: set):
    """Simplify a condition knowing literals that hold (``true``) or do not
    (``false``) whenever it is evaluated: the action's precondition."""
    if _is_literal(e) and e[0] != "not":
        return TRUE if e in true else FALSE if e in false else e
    h = e[0]
    if h == "not":
        r = _simplify(e[1], true, false)
        return FALSE if r == TRUE else TRUE if r == FALSE else _not(r)
    if h == "and":
        parts = [_simplify(x, true, false) for x in e[1:]]
        if FALSE in parts:
            return FALSE
        parts = [x for x in parts if x != TRUE]
        return _and(parts) if parts else TRUE
    if h == "or":
        parts = [_simplify(x, true, false) for x in e[1:]]
        if TRUE in parts:
            return TRUE
        parts = [x for x in parts if x != FALSE]
        return _or(parts) if parts else FALSE
    if h == "imply":
        a, b = _simplify(e[1], true, false), _simplify(e[2], true, false)
        if a == FALSE or b == TRUE:
            return TRUE
        if a == TRUE:
            return b
        return ("imply", a, b) if b != FALSE else _not(a)
    if h in ("forall", "exists"):
        body = _simplify(e[2], true, false)
        return body if body in (TRUE, FALSE) else (h, e[1], body)
    return e


def _simplify_effect(e, true: set, false: set):
    """Simplify the conditions of an effect; None when it never applies."""
    h = e[0]
    if h == "and":
        parts = [x for x in (_simplify_effect(a, true, false) for a in e[1:]) if x is not None]
        return _and(parts) if parts else None
    if h == "forall":
        body = _simplify_effect(e[2], true, false)
        return None if body is None else ("forall", e[1], body)
    if h == "when":
        c = _simplify(e[1], true, false)
        if c == FALSE:
            return None
        body = _simplify_effect(e[2], true, false)
        if body is None:
            return None
        if c == TRUE or body == ("not", c):  # (when L (not L)) is (not L)
            return body
        return ("when", c, body)
    return e


_SAN = re.compile(r"[^a-z0-9_]")


class _Names:
    """One PDDL namespace: lower-case, sanitised, unique names."""

    def __init__(self, reserved=()):
        self.by_key: dict = {}
        self.used: set[str] = set(reserved)

    def get(self, key, text: str, prefix: str = "", raw: bool = False) -> str:
        """``raw``: ``text`` is already a safe name (internal names, which
        contain '-' and so never clash with sanitised grammar names)."""
        if key in self.by_key:
            return self.by_key[key]
        base = text if raw else (_SAN.sub("_", text.lower()) or "x")
        if not prefix and not base[0].isalpha():
            base = "x" + base
        name, i = prefix + base, 2
        while name in self.used:
            name = f"{prefix}{base}_{i}"
            i += 1
        self.used.add(name)
        self.by_key[key] = name
        return name


# -- the task ------------------------------------------------------------------

@dataclass
class ActionInfo:
    kind: str           # rule | goal | combo-begin | combo-part | combo-skip | combo-end
    rule: str | None    # rule (or combo) name
    params: list[str]   # grammar variable of each PDDL parameter, in order
    alias: str | None = None  # combo part alias
    created: list[str] = field(default_factory=list)  # created variables, in rule.created order


@dataclass
class PddlTask:
    domain: str
    problem: str
    pool: int                      # number of spare objects for created symbols (all rules)
    instances: dict[str, int]      # creating rule -> how many times it may fire (its pool)
    estimated: dict[str, int]      # the relaxed estimate of ``instances`` (the default)
    base_id: int                   # id the first created symbol gets
    cost_scale: int                # PDDL cost = plan cost * cost_scale (action_costs only)
    action_costs: bool
    can_create: bool               # some compiled rule creates symbols
    relaxed_reachable: bool        # the mission is reachable in the delete relaxation
    actions: dict[str, ActionInfo] = field(default_factory=dict)
    objects: dict[str, int] = field(default_factory=dict)      # world objects
    pool_objects: list[str] = field(default_factory=list)
    combos: dict[str, bool] = field(default_factory=dict)      # combo name -> hierarchical
    hierarchical: dict[str, bool] = field(default_factory=dict)  # rule name -> hierarchical
    created_counts: dict[str, int] = field(default_factory=dict)  # creating rule -> symbols per firing

    @property
    def pool_limited(self) -> bool:
        """Whether a larger pool could make an unsolvable task solvable."""
        return self.can_create and self.relaxed_reachable

    @property
    def estimated_pool(self) -> int:
        """Number of pool objects of the relaxed estimate."""
        return sum(n * self.created_counts.get(r, 0) for r, n in self.estimated.items())

    def map_plan(self, plan: list[tuple[str, list[str]]]) -> list[Step]:
        """Turn a PDDL plan (action name, arguments) into grammar steps with
        the symbol ids the native engine would give: created symbols get
        ``base_id``, ``base_id + 1``, ... in the order the plan creates them
        (within a step, the order of ``rule.created``)."""
        steps: list[Step] = []
        combo_params: dict[str, int] | None = None
        combo_name = None
        ids = dict(self.objects)
        next_id = self.base_id
        for name, args in plan:
            info = self.actions.get(name.lower())
            if info is None:
                raise KeyError(f"plan uses unknown action '{name}'")
            if len(args) != len(info.params):
                raise ValueError(f"action {name} has {len(args)} arguments, expected {len(info.params)}")
            args = [a.lower() for a in args]
            arg_of = dict(zip(info.params, args))
            for v in info.created:
                if arg_of[v] in ids:
                    raise ValueError(f"action {name} creates '{arg_of[v]}', which already exists")
                ids[arg_of[v]] = next_id
                next_id += 1
            try:
                binding = {v: ids[a] for v, a in zip(info.params, args)}
            except KeyError as e:
                raise ValueError(f"action {name} uses object {e} before it is created") from None
            if info.kind == "rule":
                steps.append(Step(info.rule, binding, self.hierarchical.get(info.rule, False)))
            elif info.kind == "combo-begin":
                combo_params, combo_name = {}, info.rule
            elif info.kind == "combo-part":
                assert combo_params is not None and combo_name == info.rule
                combo_params.update({f"{info.alias}.{v}": s for v, s in binding.items()})
            elif info.kind == "combo-end":
                assert combo_params is not None and combo_name == info.rule
                steps.append(Step(info.rule, combo_params, self.combos.get(info.rule, False)))
                combo_params = combo_name = None
        return steps

    def write(self, directory) -> tuple[str, str]:
        import os
        d = os.fspath(directory)
        dp, pp = os.path.join(d, "domain.pddl"), os.path.join(d, "problem.pddl")
        with open(dp, "w") as f:
            f.write(self.domain)
        with open(pp, "w") as f:
            f.write(self.problem)
        return dp, pp


# -- the compiler --------------------------------------------------------------

_MAX_SCALE = 10 ** 6


class _Compiler:
    def __init__(self, grammar: Grammar, world: WorldModel | State, mission: Mission):
        self.g = grammar
        self.th = grammar.types
        self.mission = mission
        self.start = world if isinstance(world, State) else State.from_model(world)
        Goal(grammar, mission, self.start)  # raises MissionError for a bad mission
        self.base_id = self.start.next_id
        self._select_rules()
        self._collect_vocabulary()

    # -- which rules plan ------------------------------------------------------
    def _select_rules(self) -> None:
        g = self.g
        for r in g.rules.values():
            if r.active:
                try:
                    c = r.plan_cost
                except ZeroDivisionError:
                    raise UnsupportedFeature(f"rule '{r.name}' has success probability 0") from None
                if not math.isfinite(c) or c < 0:
                    raise UnsupportedFeature(f"rule '{r.name}' has cost {c}: PDDL action costs must be "
                                             f"finite and non-negative")
        active = [r for r in g.rules.values() if r.active]
        # Dormant rules plan only once some applied rule activates them.  Inside
        # a combo the parts' activates apply, and the combo's own after them
        # (as in agm.rewrite).
        chosen = {r.name for r in active if not r.needs_activation}
        while True:
            activated = set()
            for name in chosen:
                r = g.rules[name]
                if isinstance(r, ComboRule):
                    for p in r.parts:
                        activated |= set(g.rules[p.rule].activates)
                    activated |= set(r.activates)
                else:
                    activated |= set(r.activates)
            more = {r.name for r in active if r.needs_activation and r.name in activated} - chosen
            if not more:
                break
            chosen |= more
        self.rules: list[Rule] = [r for r in active if r.name in chosen and isinstance(r, Rule)]
        self.combos: list[ComboRule] = [r for r in active if r.name in chosen and isinstance(r, ComboRule)]
        self.dormant = {n for n in chosen if g.rules[n].needs_activation}
        for c in self.combos:
            for p in c.parts:
                if not isinstance(g.rules.get(p.rule), Rule):
                    raise UnsupportedFeature(f"combo rule '{c.name}': part '{p.alias}' is not a plain rule")

    def _all_plain(self) -> list[Rule]:
        """Rules whose bodies are compiled (standalone or as combo parts)."""
        out = {r.name: r for r in self.rules}
        for c in self.combos:
            for p in c.parts:
                out.setdefault(p.rule, self.g.rules[p.rule])
        return list(out.values())

    # -- vocabulary ------------------------------------------------------------
    def _collect_vocabulary(self) -> None:
        pattern_types: set[str] = set()
        labels: set[str] = set()
        consts: set[int] = set()
        for r in self._all_plain():
            pattern_types.update(n.type for n in r.lhs.nodes.values())
            for p in (r.lhs, r.rhs):
                labels.update(l.label for l in p.links)
            for f in (r.precondition, r.effect):
                if f is not None:
                    pattern_types.update(F.quantified_types(f).values())
                    labels.update(a.label for a, _ in F.link_atoms(f))
                    consts.update(int(t) for t in F.free_terms(f) if is_int(t))
        m = self.mission
        pattern_types.update(n.type for n in m.pattern.nodes.values())
        labels.update(l.label for l in m.pattern.links)
        if m.precondition is not None:
            pattern_types.update(F.quantified_types(m.precondition).values())
            labels.update(a.label for a, _ in F.link_atoms(m.precondition))
            consts.update(int(t) for t in F.free_terms(m.precondition) if is_int(t))
        for c in consts:
            if c not in self.start.types:
                raise UnsupportedFeature(f"a formula refers to symbol {c}, which is not in the world")
        # Constants an effect{} adds links to, when some rule deletes symbols: the
        # engine drops such an atom once the symbol is gone, so these get an
        # (alive ?x) fact that deletion removes.
        deleting = any(r.deleted for r in self._all_plain())
        self.alive = set()
        if deleting:
            for r in self._all_plain():
                if r.effect is not None:
                    for a, positive in F.link_atoms(r.effect):
                        if positive:
                            self.alive |= {int(t) for t in (a.src, a.dst) if is_int(t) and t not in r.variables}
        self.ptypes = pattern_types
        self.labels = labels
        preds = _Names()
        self.type_pred = {t: preds.get(("T", t), t, "is-") for t in sorted(pattern_types)}
        self.link_pred = {l: preds.get(("L", l), l, "link-") for l in sorted(labels)}
        acts = _Names(reserved={"achieve-mission"})
        self.action_name = {}
        for r in self.rules:
            self.action_name[r.name] = acts.get(("R", r.name), r.name)
        for c in self.combos:
            self.action_name[c.name] = acts.get(("R", c.name), c.name)
        self.act_names = acts
        self.preds = preds
        self.activated_pred = {n: preds.get(("A", n), n, "activated-") for n in sorted(self.dormant)}
        # Per creating rule: (pool-free-R ?first) the next free instance, (pool-slot-R ?v1 .. ?vn)
        # the objects of each instance, (pool-succ-R ?a ?b) the order of instances.
        self.pool_preds = {}
        self.pool_obj_base = {}
        objs = _Names()
        for r in self._all_plain():
            if r.created:
                base = _SAN.sub("_", r.name.lower())
                self.pool_preds[r.name] = tuple(preds.get(("P", k, r.name), f"pool-{k}-{base}", raw=True)
                                                for k in ("free", "slot", "succ"))
                self.pool_obj_base[r.name] = objs.get(r.name, r.name)

    # -- type helpers --------------------------------------------------------------
    def types_of(self, pattern_type: str) -> set[str]:
        """Type predicates a symbol matching ``pattern_type`` may carry."""
        out = set()
        for t in self.th.descendants(pattern_type):
            out |= self.th.ancestors(t)
        return out & self.ptypes

    def surely_of(self, pattern_type: str) -> set[str]:
        """Type predicates every symbol matching ``pattern_type`` carries."""
        out = None
        for t in self.th.descendants(pattern_type):
            out = self.preds_of(t) if out is None else out & self.preds_of(t)
        return out or set()

    def preds_of(self, concrete: str) -> set[str]:
        """Type predicates true for a symbol of concrete type ``concrete``."""
        return self.th.ancestors(concrete) & self.ptypes

    def overlap(self, a: str, b: str) -> bool:
        return bool(self.th.descendants(a) & self.th.descendants(b))

    @staticmethod
    def obj(sid: int) -> str:
        return f"s{sid}" if sid >= 0 else f"sn{-sid}"

    # -- formulas --------------------------------------------------------------
    def _term(self, t: str, env: dict) -> tuple[str, str, str | None]:
        """(kind, pddl term, detail): kind r = rule/mission variable (detail:
        its name), q = quantified variable (its type), c = constant (its id)."""
        if t in env:
            return env[t]
        if is_int(t):
            self.referenced.add(int(t))
            return ("c", self.obj(int(t)), int(t))
        raise UnsupportedFeature(f"unknown term '{t}'")

    def _qvar(self, name: str) -> str:
        self.qcount += 1
        return f"?{_SAN.sub('_', name.lower())}-{self.qcount}"

    def condition(self, f: F.Formula, env: dict, ctx: str) -> tuple:
        """A precondition / effect condition as a PDDL goal description."""
        if isinstance(f, F.LinkAtom):
            return (self.link_pred[f.label], self._term(f.src, env)[1], self._term(f.dst, env)[1])
        if isinstance(f, F.Eq):
            a, b = self._term(f.a, env)[1], self._term(f.b, env)[1]
            return ("and",) if a == b else ("=", a, b)
        if isinstance(f, F.Not):
            inner = self.condition(f.arg, env, ctx)
            return ("or",) if inner == ("and",) else _not(inner)
        if isinstance(f, F.And):
            return _and([self.condition(a, env, ctx) for a in f.args]) if f.args else ("and",)
        if isinstance(f, F.Or):
            if not f.args:
                return ("or",)
            return _or([self.condition(a, env, ctx) for a in f.args])
        if isinstance(f, (F.Forall, F.Exists)):
            env2 = dict(env)
            vs, tys = [], []
            for v, t in f.vars:
                pv = self._qvar(v)
                env2[v] = ("q", pv, t)
                vs.append(pv)
                tys.append((self.type_pred[t], pv))
            body = self.condition(f.body, env2, ctx)
            if isinstance(f, F.Forall):
                return ("forall", tuple(vs), ("imply", _and(tys), body))
            return ("exists", tuple(vs), _and([*tys, body]))
        if isinstance(f, F.When):  # as a condition: cond implies effect
            return ("imply", self.condition(f.cond, env, ctx), self.condition(f.effect, env, ctx))
        raise UnsupportedFeature(f"{ctx}: cannot compile {type(f).__name__}")

    def _flatten_effect(self, f, env, qvars, conds, out, ctx):
        """Collect (qvars, conditions, positive, label, src term, dst term)."""
        if isinstance(f, F.LinkAtom):
            out.append((tuple(qvars), tuple(conds), True, f.label, self._term(f.src, env),
                        self._term(f.dst, env)))
        elif isinstance(f, F.Not):
            if not isinstance(f.arg, F.LinkAtom):
                raise UnsupportedFeature(f"{ctx}: effects can only negate link atoms, found {F.to_text(f)}")
            a = f.arg
            out.append((tuple(qvars), tuple(conds), False, a.label, self._term(a.src, env),
                        self._term(a.dst, env)))
        elif isinstance(f, F.And):
            for a in f.args:
                self._flatten_effect(a, env, qvars, conds, out, ctx)
        elif isinstance(f, F.Forall):
            env2 = dict(env)
            qv, cs = list(qvars), list(conds)
            for v, t in f.vars:
                pv = self._qvar(v)
                env2[v] = ("q", pv, t)
                qv.append((pv, t))
                cs.append(self._effect_domain(t, pv))
            self._flatten_effect(f.body, env2, qv, cs, out, ctx)
        elif isinstance(f, F.When):
            c = self.condition(f.cond, env, ctx)
            self._flatten_effect(f.effect, env, qvars, [*conds, c], out, ctx)
        elif isinstance(f, F.Retype):
            raise UnsupportedFeature(f"{ctx}: {F.to_text(f)} (retype in an effect) has no PDDL export yet; "
                                     f"the native planner handles it")
        else:
            raise UnsupportedFeature(f"{ctx}: '{type(f).__name__.lower()}' cannot be an effect: {F.to_text(f)}")

    def _effect_domain(self, t: str, pv: str) -> tuple:
        """``pv`` is a symbol an effect's ``forall pv:t`` ranges over: as the
        original, the symbols after the rewrite (created ones in, deleted ones
        out, retyped ones by their new type) unless the grammar chose
        ``effect_domain = before``."""
        base = (self.type_pred[t], pv)
        r, P = self._rule, self._current_params
        if r.semantics.effect_domain == "before":
            return base
        th = self.th
        ins = [P[c] for c in r.created if th.is_a(r.rhs.nodes[c].type, t)]
        ins += [P[v] for v, new in r.retyped.items() if th.is_a(new, t)]
        outs = [P[v] for v, new in r.retyped.items() if not th.is_a(new, t) and self.overlap(r.lhs.nodes[v].type, t)]
        outs += [P[d] for d in r.deleted if self.overlap(r.lhs.nodes[d].type, t)]
        before = _and([base, *(("not", ("=", pv, x)) for x in outs)]) if outs else base
        return _or([before, *(("=", pv, x) for x in ins)]) if ins else before

    def _cancelled(self, add, later) -> tuple | None:
        """The condition (pre-state) under which the effect deletion ``later``,
        written after the addition ``add``, removes the same link -- the later
        literal wins in the original -- or None if it never does."""
        aq, _, _, _, *a_ends = add
        dq, dconds, _, _, *d_ends = later
        created = set(self._rule.created)
        shared = {q for q, _ in aq}
        subst: dict[str, str] = {}
        checks = []
        for ta, td in zip(a_ends, d_ends):
            if td[0] == "q" and td[1] not in shared:
                if td[1] in subst and subst[td[1]] != ta[1]:
                    checks.append(("=", subst[td[1]], ta[1]))
                else:
                    subst[td[1]] = ta[1]
            elif ta[0] == td[0] == "r" or ta[0] == td[0] == "c":
                if ta[1] != td[1]:
                    return None  # two rule variables (an injective match), or two ids
            elif any(t[0] == "r" and t[2] in created for t in (ta, td)) and "c" in (ta[0], td[0]):
                return None  # a created symbol is no constant of the world
            elif ta[1] != td[1]:
                checks.append(("=", ta[1], td[1]))
        cond = _subst(_and(list(dconds)), subst) if dconds else ("and",)
        rest = tuple(q for q, _ in dq if q not in subst and q not in shared)
        if rest:
            cond = ("exists", rest, cond)
        return _and([*checks, cond]) if checks or cond != ("and",) else ("and",)

    # -- one rule body -------------------------------------------------------------
    def rule_body(self, r: Rule, check_dormant: bool = True):
        """Parameters (grammar var, pddl var), preconditions and effects of a rule."""
        self.qcount = 0
        vnames = _Names()
        env = {}
        params: list[tuple[str, str]] = []
        for v in [*r.lhs.nodes, *r.created]:
            pv = "?" + vnames.get(v, v)
            env[v] = ("r", pv, v)
            params.append((v, pv))
        P = {v: pv for v, pv in params}
        self._current_params = P
        self._rule = r
        pre: list = []
        eff: list = []
        lhs = r.lhs.nodes
        for v, n in lhs.items():
            pre.append((self.type_pred[n.type], P[v]))
        names = list(lhs)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                if self.overlap(lhs[a].type, lhs[b].type):
                    pre.append(("not", ("=", P[a], P[b])))
        for l in r.lhs.links:
            atom = (self.link_pred[l.label], P[l.src], P[l.dst])
            pre.append(("not", atom) if l.negated else atom)
        if check_dormant and r.needs_activation:
            pre.append((self.activated_pred[r.name],))
        ctx = f"rule '{r.name}'"
        if r.precondition is not None:
            c = self.condition(r.precondition, env, ctx + " precondition")
            if c != ("and",):
                pre.append(c)
        # Creation: the rule's next free pool instance.
        created = r.created
        if created:
            cv = [P[v] for v in created]
            free, slot, succ = self.pool_preds[r.name]
            pre.append((free, cv[0]))
            if len(cv) > 1:
                pre.append((slot, *cv))
            eff.append(("not", (free, cv[0])))
            eff.append(("forall", ("?pool-next",), ("when", (succ, cv[0], "?pool-next"),
                                                     (free, "?pool-next"))))
            for v in created:
                for t in sorted(self.preds_of(r.rhs.nodes[v].type)):
                    eff.append((self.type_pred[t], P[v]))
        # Retyping.
        for v, new in r.retyped.items():
            keep = self.preds_of(new)
            for t in sorted(self.types_of(lhs[v].type) - keep):
                eff.append(("not", (self.type_pred[t], P[v])))
            for t in sorted(keep - self.surely_of(lhs[v].type)):
                eff.append((self.type_pred[t], P[v]))
        # Deletion: every type predicate and every link touching the symbol.
        for v in r.deleted:
            for t in sorted(self.types_of(lhs[v].type)):
                eff.append(("not", (self.type_pred[t], P[v])))
            if self.alive:
                eff.append(("not", ("alive", P[v])))
            if self.labels:
                dels = []
                for l in sorted(self.labels):
                    lp = self.link_pred[l]
                    dels += [("not", (lp, P[v], "?del-other")), ("not", (lp, "?del-other", P[v]))]
                eff.append(("forall", ("?del-other",), _and(dels)))
        created_set = set(created)
        for s, d, l in r.links_deleted:
            if s in created_set or d in created_set:
                continue
            eff.append(("not", (self.link_pred[l], P[s], P[d])))
        # effect{}: flattened, conditions in the pre-state.
        entries = []
        if r.effect is not None:
            self._flatten_effect(r.effect, env, [], [], entries, ctx + " effect")
        deleted = set(r.deleted)
        for s, d, l in r.links_created:
            atom = (self.link_pred[l], P[s], P[d])
            clash = [self._clash(e, s, d, created_set) for e in entries if not e[2] and e[3] == l]
            clash = [c for c in clash if c is not None]
            if not clash:
                eff.append(atom)
            else:
                cond = _or(clash)
                if cond != ("and",):  # not deleted unconditionally
                    eff.append(("when", _not(cond), atom))
        if r.semantics.effect_order == "sequence":
            entries = self._in_order(entries)
        groups: dict[tuple, list] = {}
        for qvars, conds, positive, label, a, b in entries:
            lit = (self.link_pred[label], a[1], b[1])
            conds = list(conds)
            if positive:
                if any(t[0] == "r" and t[2] in deleted for t in (a, b)):
                    continue  # the engine drops atoms on deleted symbols
                for t in (a, b):
                    if t[0] == "r":
                        continue
                    if t[0] == "c" and t[2] in self.alive:
                        conds.append(("alive", t[1]))
                    for dv in r.deleted:
                        if t[0] == "c" or self.overlap(t[2], lhs[dv].type):
                            conds.append(("not", ("=", t[1], P[dv])))
            else:
                lit = ("not", lit)
            key = (tuple(q for q, _ in qvars), tuple(dict.fromkeys(conds)))
            groups.setdefault(key, []).append(lit)
        for (qv, conds), lits in groups.items():
            body = _and(lits)
            if conds:
                body = ("when", _and(list(conds)), body)
            if qv:
                body = ("forall", qv, body)
            eff.append(body)
        for a in r.activates:
            if a in self.activated_pred:
                eff.append((self.activated_pred[a],))
        return params, pre, self._simplified(pre, eff)

    def _in_order(self, entries: list) -> list:
        """Effect entries with each addition conditioned on no later deletion
        of the same link (PDDL lets additions win; the original applies the
        literals in order); additions a later deletion always cancels go."""
        out = []
        for i, e in enumerate(entries):
            if not e[2]:
                out.append(e)
                continue
            clashes = [c for later in entries[i + 1:] if not later[2] and later[3] == e[3]
                       for c in [self._cancelled(e, later)] if c is not None]
            if not clashes:
                out.append(e)
            elif ("and",) not in clashes:
                out.append((e[0], (*e[1], _not(_or(clashes))), *e[2:]))
        return out

    @staticmethod
    def _simplified(pre: list, eff: list) -> list:
        """Effects with the conditions the precondition decides removed."""
        true = {p for p in pre if _is_literal(p) and p[0] != "not"}
        false = {p[1] for p in pre if _is_literal(p) and p[0] == "not"}
        out = []
        for e in eff:
            e = _simplify_effect(e, true, false)
            if e is not None:
                out.extend(e[1:] if e[0] == "and" else [e])
        return out

    def _clash(self, entry, s: str, d: str, created: set[str]):
        """The condition (pre-state) under which an effect deletion removes the
        RHS-created link (s, d), or None if it never does."""
        qvars, conds, _, _, a, b = entry
        subst: dict[str, str] = {}
        checks = []
        for term, var in ((a, s), (b, d)):
            kind, pterm, extra = term
            pvar = self._rule_pvar(var)
            if kind == "r":
                if extra != var:
                    return None  # distinct rule variables are distinct symbols
            elif kind == "c":
                if var in created:
                    return None
                checks.append(("=", pvar, pterm))
            else:  # quantified: its domain condition (in conds) says whether it may be var
                if var in created and self._rule.semantics.effect_domain == "before":
                    return None
                if pterm in subst and subst[pterm] != pvar:
                    return None
                subst[pterm] = pvar
        cond = _subst(_and(list(conds)), subst) if conds else ("and",)
        rest = tuple(q for q, _ in qvars if q not in subst)
        if rest:
            cond = ("exists", rest, cond)
        return _and([*checks, cond]) if checks or cond != ("and",) else ("and",)

    def _rule_pvar(self, var: str) -> str:
        return self._current_params[var]

    # -- the whole task --------------------------------------------------------------
    def compile(self, pool: int | dict[str, int] | None) -> PddlTask:
        reachable, estimate = relaxed_analysis(self)
        creating = {r.name: len(r.created) for r in self._all_plain() if r.created}
        if pool is None:
            instances = dict(estimate)
        elif isinstance(pool, int):
            instances = {name: pool for name in creating}
        else:
            instances = {name: int(pool.get(name, 0)) for name in creating}
        if any(n < 0 for n in instances.values()):
            raise ValueError("pool sizes must be >= 0")
        instances = {name: instances.get(name, 0) for name in creating}
        self.referenced: set[int] = set()
        self._cpreds: list[str] = []
        can_create = bool(creating)
        actions_txt: list[str] = []
        infos: dict[str, ActionInfo] = {}
        costs = {}
        for r in self.rules:
            costs[r.name] = r.plan_cost
        for c in self.combos:
            costs[c.name] = c.plan_cost
        values = set(costs.values())
        # Combos need real costs: their begin action carries the cost, the rest is free.
        action_costs = len(values) > 1 or bool(self.combos)
        scale = _cost_scale(values) if action_costs else 1
        idle = bool(self.combos)
        bodies = []  # (name, info, params, pre, eff, cost)

        for r in self.rules:
            params, pre, eff = self.rule_body(r)
            if idle:
                pre = [("idle",), *pre]
            name = self.action_name[r.name]
            bodies.append((name, ActionInfo("rule", r.name, [v for v, _ in params], created=list(r.created)),
                           params, pre, eff, costs[r.name]))
        for c in self.combos:
            bodies += self._combo_actions(c, costs[c.name])
        goal_action, goal = self._mission(idle)
        if goal_action is not None:
            bodies.append(goal_action)

        req = {":strips"}
        for name, info, params, pre, eff, cost in bodies:
            pre_e = _and(pre) if pre else ("and",)
            eff_l = list(eff)
            if action_costs and cost:
                eff_l.append(("increase", ("total-cost",), str(round(cost * scale))))
            eff_e = _and(eff_l) if eff_l else ("and",)
            _requirements(pre_e, eff_e, req)
            infos[name] = info
            ptxt = " ".join(pv for _, pv in params)
            actions_txt.append(
                f"  (:action {name}\n"
                f"    :parameters ({ptxt})\n"
                f"    :precondition {_pretty(pre_e, 4)}\n"
                f"    :effect {_pretty(eff_e, 4)})")
        _requirements(goal, ("and",), req)
        if action_costs:
            req.add(":action-costs")

        # Predicates.
        preds = [f"({p} ?x)" for p in sorted(self.type_pred.values())]
        preds += [f"({p} ?src ?dst)" for p in sorted(self.link_pred.values())]
        for name in creating:
            free, slot, succ = self.pool_preds[name]
            preds.append(f"({free} ?p)")
            if creating[name] > 1:
                preds.append(f"({slot} " + " ".join(f"?p{i + 1}" for i in range(creating[name])) + ")")
            preds.append(f"({succ} ?p ?q)")
        preds += [f"({p})" for p in sorted(self.activated_pred.values())]
        if self.alive:
            preds.append("(alive ?x)")
        preds += self._cpreds + (["(idle)"] if idle else [])
        if goal_action is not None:
            preds.append("(mission-achieved)")

        # Objects: world symbols that can matter (carry a type predicate or are
        # named by a formula / the mission), pool objects.
        objects = {}
        for sid, typ in sorted(self.start.types.items()):
            if self.preds_of(typ) or sid in self.referenced:
                objects[self.obj(sid)] = sid
        for sid in self.referenced:
            objects.setdefault(self.obj(sid), sid)
        pool_objs = []
        pool_init = []
        for name, n in instances.items():
            r = self.g.rules[name]
            free, slot, succ = self.pool_preds[name]
            base = self.pool_obj_base[name]
            vn = _Names()
            cvars = [vn.get(v, v) for v in r.created]
            firsts = []
            for k in range(1, n + 1):
                inst = [f"{base}-{k}-{v}" for v in cvars]
                pool_objs += inst
                firsts.append(inst[0])
                if len(inst) > 1:
                    pool_init.append(f"({slot} {' '.join(inst)})")
            if firsts:
                pool_init.append(f"({free} {firsts[0]})")
                pool_init += [f"({succ} {a} {b})" for a, b in zip(firsts, firsts[1:])]
        constants = sorted((self.obj(s) for s in self.referenced), key=_natural)
        others = [o for o in sorted(objects, key=_natural) if objects[o] not in self.referenced]

        init = []
        for o in sorted(objects, key=_natural):
            for t in sorted(self.preds_of(self.start.types[objects[o]])):
                init.append(f"({self.type_pred[t]} {o})")
        for s, d, l in sorted(self.start.links):
            if l in self.link_pred and self.obj(s) in objects and self.obj(d) in objects:
                init.append(f"({self.link_pred[l]} {self.obj(s)} {self.obj(d)})")
        init += [f"(alive {self.obj(c)})" for c in sorted(self.alive)]
        init += pool_init
        if idle:
            init.append("(idle)")
        if action_costs:
            init.append("(= (total-cost) 0)")

        dom_name = _SAN.sub("_", (self.g.name or "").lower()).strip("_") or "grammar"
        if not dom_name[0].isalpha():
            dom_name = "g" + dom_name
        lines = [f"; AGM grammar '{self.g.name}' compiled by agm.pddl", f"(define (domain {dom_name})",
                 f"  (:requirements {' '.join(sorted(req, key=_REQ_ORDER.index))})"]
        if constants:
            lines.append(f"  (:constants {' '.join(constants)})")
        lines.append("  (:predicates\n    " + "\n    ".join(preds) + ")")
        if action_costs:
            lines.append("  (:functions (total-cost))")
        lines += actions_txt
        lines.append(")")
        domain = "\n".join(lines) + "\n"

        objs = others + pool_objs
        plines = [f"(define (problem {dom_name}-mission)", f"  (:domain {dom_name})"]
        if objs:
            plines.append(f"  (:objects {' '.join(objs)})")
        plines.append("  (:init\n    " + "\n    ".join(init) + ")")
        plines.append(f"  (:goal {_pretty(goal, 2)})")
        if action_costs:
            plines.append("  (:metric minimize (total-cost))")
        plines.append(")")
        problem = "\n".join(plines) + "\n"
        hier = {r.name: r.hierarchical for r in self.rules}
        return PddlTask(domain, problem, len(pool_objs), instances, estimate, self.base_id, scale,
                        action_costs, can_create, reachable, infos, objects, pool_objs,
                        {c.name: c.hierarchical for c in self.combos}, hier, creating)

    # -- combos ------------------------------------------------------------------
    def _combo_actions(self, c: ComboRule, cost: float) -> list:
        """begin / part (one per binding variant) / skip / end actions of a combo."""
        cname = self.action_name[c.name]
        n = len(c.parts)
        classes: dict[tuple[str, str], int] = {}
        for i, eq in enumerate(c.where):
            for ref in eq:
                classes[ref] = i  # a reference in two lines: the later wins, as in agm.rewrite
        touches = [{classes[(p.alias, v)] for v in self.g.rules[p.rule].variables if (p.alias, v) in classes}
                   for p in c.parts]
        # Whether a class is bound before part k: 'no', 'yes' (an earlier
        # mandatory part binds it) or 'maybe' (only optional ones do).
        status = []
        for k in range(n):
            st = {}
            for i in touches[k]:
                earlier = [c.parts[j] for j in range(k) if i in touches[j]]
                st[i] = "no" if not earlier else "yes" if any(not p.optional for p in earlier) else "maybe"
            status.append(st)
        read = {i for k in range(n) for i, x in status[k].items() if x != "no"}       # needs (bind-I ?x)
        maybe = {i for k in range(n) for i, x in status[k].items() if x == "maybe"}  # needs (bound-I)
        at = [self.preds.get(("C", c.name, "at", k), f"{cname}-at-{k}", raw=True) for k in range(n + 1)]
        guard = all(p.optional for p in c.parts)  # else a mandatory part guarantees one was applied
        applied = self.preds.get(("C", c.name, "applied"), f"{cname}-applied", raw=True) if guard else None
        bound = {i: self.preds.get(("C", c.name, "bound", i), f"{cname}-bound-{i}", raw=True)
                 for i in sorted(maybe)}
        bind = {i: self.preds.get(("C", c.name, "bind", i), f"{cname}-bind-{i}", raw=True) for i in sorted(read)}
        self._cpreds += [f"({p})" for p in at] + ([f"({applied})"] if guard else [])
        self._cpreds += [f"({p})" for p in bound.values()] + [f"({p} ?x)" for p in bind.values()]
        out = []
        begin_pre = [("idle",)]
        if c.needs_activation:
            begin_pre.append((self.activated_pred[c.name],))
        out.append((self.act_names.get(("B", c.name), f"begin-{cname}", raw=True),
                    ActionInfo("combo-begin", c.name, []), [], begin_pre, [("not", ("idle",)), (at[0],)], cost))
        for k, part in enumerate(c.parts):
            r: Rule = self.g.rules[part.rule]
            alias = _SAN.sub("_", part.alias.lower())
            later = set().union(*touches[k + 1:]) if k + 1 < n else set()
            mine: dict[int, list[str]] = {}
            for v in r.variables:
                if (part.alias, v) in classes:
                    mine.setdefault(classes[(part.alias, v)], []).append(v)
            # Two variables of one part in one class would be one symbol: never applies.
            if all(len(vs) == 1 for vs in mine.values()):
                options = []
                for i, (v,) in mine.items():
                    opts = []
                    if status[k][i] != "no" and v not in r.created:  # a created symbol is new
                        opts.append((i, v, True))
                    if status[k][i] != "yes":
                        opts.append((i, v, False))
                    options.append(opts)
                variants = _product(options)
                for vi, variant in enumerate(variants):
                    params, pre, eff = self.rule_body(r, check_dormant=False)
                    P = dict(params)
                    pre = [(at[k],), *pre]
                    eff = [*eff, ("not", (at[k],)), (at[k + 1],)] + ([(applied,)] if guard else [])
                    for i, v, is_bound in variant:
                        if is_bound:
                            pre.append((bind[i], P[v]))
                            continue
                        if status[k][i] == "maybe":
                            pre.append(("not", (bound[i],)))
                        if i in later:
                            eff.append((bind[i], P[v]))
                            if i in maybe:
                                eff.append((bound[i],))
                    suffix = f"-{alias}" + (f"-v{vi + 1}" if len(variants) > 1 else "")
                    name = self.act_names.get(("P", c.name, k, vi), f"{cname}-{k + 1}{suffix}", raw=True)
                    out.append((name, ActionInfo("combo-part", c.name, [v for v, _ in params], part.alias,
                                                 list(r.created)), params, pre, eff, 0))
            if part.optional:
                name = self.act_names.get(("S", c.name, k), f"{cname}-{k + 1}-skip-{alias}", raw=True)
                out.append((name, ActionInfo("combo-skip", c.name, []), [], [(at[k],)],
                            [("not", (at[k],)), (at[k + 1],)], 0))
        end_pre = [(at[n],)] + ([(applied,)] if guard else [])
        end_eff = [("not", (at[n],)), ("idle",)] + ([("not", (applied,))] if guard else [])
        for i in sorted(maybe):
            end_eff.append(("not", (bound[i],)))
        for i in sorted(read):
            end_eff.append(("forall", ("?x",), ("not", (bind[i], "?x"))))
        for a in c.activates:  # the combo's own activates, after its parts (agm.rewrite)
            if a in self.activated_pred:
                end_eff.append((self.activated_pred[a],))
        out.append((self.act_names.get(("E", c.name), f"end-{cname}", raw=True),
                    ActionInfo("combo-end", c.name, []), [], end_pre, end_eff, 0))
        return out

    # -- mission ---------------------------------------------------------------------
    def _mission(self, idle: bool):
        m = self.mission
        nodes = m.pattern.nodes
        vnames = _Names()
        env = {}
        params = []
        for v in m.variables:
            pv = "?" + vnames.get(v, v)
            env[v] = ("r", pv, v)
            params.append((v, pv))
        for c, sid in m.constants.items():
            env[c] = ("c", self.obj(sid), sid)
            self.referenced.add(sid)
        T = {n: env[n][1] for n in nodes}
        pre = [("idle",)] if idle else []
        for n, node in nodes.items():
            pre.append((self.type_pred[node.type], T[n]))
        names = list(nodes)
        consts = set(m.constants)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                if a in consts and b in consts:
                    continue  # distinct ids are distinct objects
                if self.overlap(nodes[a].type, nodes[b].type):
                    pre.append(("not", ("=", T[a], T[b])))
        for l in m.pattern.links:
            atom = (self.link_pred[l.label], T[l.src], T[l.dst])
            pre.append(("not", atom) if l.negated else atom)
        if m.precondition is not None:
            self.qcount = 0
            c = self.condition(m.precondition, env, "mission precondition")
            if c != ("and",):
                pre.append(c)
        if not params and all(_is_literal(p) for p in pre):
            return None, _and(pre) if pre else ("and",)
        action = ("achieve-mission", ActionInfo("goal", None, [v for v, _ in params]), params, pre,
                  [("mission-achieved",)], 0)
        return action, ("mission-achieved",)


def _product(options: list[list]) -> list[list]:
    out = [[]]
    for opts in options:
        out = [o + [x] for o in out for x in opts]
    return out


def _natural(name: str):
    m = re.match(r"([a-z]+)(\d+)$", name)
    return (m.group(1), int(m.group(2))) if m else (name, 0)


def _cost_scale(values) -> int:
    den = 1
    for v in values:
        fr = Fraction(v).limit_denominator(_MAX_SCALE)
        den = den * fr.denominator // math.gcd(den, fr.denominator)
        if den > _MAX_SCALE:
            return _MAX_SCALE
    return den


_REQ_ORDER = [":strips", ":negative-preconditions", ":equality", ":disjunctive-preconditions",
              ":existential-preconditions", ":universal-preconditions", ":conditional-effects",
              ":action-costs"]


def _requirements(pre, eff, req: set) -> None:
    def gd(e, neg=False):
        if isinstance(e, str):
            return
        h = e[0]
        if h == "not":
            inner = e[1]
            if _is_literal(inner):
                if inner[0] == "=":
                    req.add(":equality")
                else:
                    req.add(":negative-preconditions")
            else:
                req.add(":disjunctive-preconditions")
                gd(inner, not neg)
        elif h == "and":
            for x in e[1:]:
                gd(x, neg)
        elif h in ("or", "imply"):
            req.add(":disjunctive-preconditions")
            for x in e[1:]:
                gd(x, neg)
        elif h == "exists":
            req.add(":existential-preconditions")
            gd(e[2], neg)
        elif h == "forall":
            req.add(":universal-preconditions")
            gd(e[2], neg)
        elif h == "=":
            req.add(":equality")

    def ef(e):
        h = e[0]
        if h == "and":
            for x in e[1:]:
                ef(x)
        elif h == "forall":
            req.add(":conditional-effects")
            ef(e[2])
        elif h == "when":
            req.add(":conditional-effects")
            gd(e[1])
            ef(e[2])

    gd(pre)
    ef(eff)


# -- relaxed analysis: reachability and the default pool ---------------------------

def relaxed_analysis(comp: _Compiler) -> tuple[bool, dict[str, int]]:
    """(is the mission reachable in the delete relaxation, instances per
    creating rule).  See "Object pool" in the module docstring."""
    th = comp.th
    start = comp.start
    rules = comp._all_plain()
    parts = {p.rule for c in comp.combos for p in c.parts}  # no dormant check inside combos
    inf = math.inf
    cost: dict[tuple, float] = {("T", t): 0.0 for t in start.types.values()}
    for s, d, l in start.links:
        cost[("L", l, start.types[s], start.types[d])] = 0.0
    world = set(cost)
    best: dict[tuple, tuple[float, tuple]] = {}  # fact -> (h_max, (rule, how, detail)) of its best producer
    links_by_label: dict[str, set] = {}
    for f in cost:
        if f[0] == "L":
            links_by_label.setdefault(f[1], set()).add(f)

    def reach_types(t):
        return sorted((c for c in th.descendants(t) if ("T", c) in cost), key=lambda c: (cost[("T", c)], c))

    def link_cands(label, ts, td):
        ds, dd = th.descendants(ts), th.descendants(td)
        return sorted((f for f in links_by_label.get(label, ()) if f[2] in ds and f[3] in dd),
                      key=lambda f: (cost[f], f))

    applicable: set[str] = set()
    changed, rounds = True, 0
    while changed and rounds < 10000:
        changed, rounds = False, rounds + 1
        all_types = sorted(f[1] for f in cost if f[0] == "T")
        produced: list[tuple[tuple, float, tuple]] = []
        for r in rules:
            cands, pre_cost, ok = {}, 0.0, True
            for v, n in r.lhs.nodes.items():
                cands[v] = reach_types(n.type)
                if not cands[v]:
                    ok = False
                    break
                pre_cost = max(pre_cost, cost[("T", cands[v][0])])
            if not ok:
                continue
            for l in r.lhs.positive:
                c = link_cands(l.label, r.lhs.nodes[l.src].type, r.lhs.nodes[l.dst].type)
                if not c:
                    ok = False
                    break
                pre_cost = max(pre_cost, cost[c[0]])
            if not ok:
                continue
            if r.needs_activation and r.name not in parts:
                if ("A", r.name) not in cost:
                    continue
                pre_cost = max(pre_cost, cost[("A", r.name)])
            applicable.add(r.name)
            base = pre_cost + r.plan_cost

            def post_types(v):
                if v in r.created or v in r.retyped:
                    return [r.rhs.nodes[v].type]
                return cands[v]

            for v in r.created:
                produced.append((("T", r.rhs.nodes[v].type), base, (r.name, "create", v)))
            for v, new_t in r.retyped.items():
                produced.append((("T", new_t), base, (r.name, "retype", v)))
                for f in [f for f in cost if f[0] == "L"]:
                    c = max(pre_cost, cost[f]) + r.plan_cost
                    if f[2] in cands[v]:
                        produced.append((("L", f[1], new_t, f[3]), c, (r.name, "move", f)))
                    if f[3] in cands[v]:
                        produced.append((("L", f[1], f[2], new_t), c, (r.name, "move", f)))
            for s, d, l in r.links_created:
                for a in post_types(s):
                    for b in post_types(d):
                        produced.append((("L", l, a, b), base, (r.name, "link", None)))
            if r.effect is not None:
                qtypes = F.quantified_types(r.effect)
                for atom, positive in F.link_atoms(r.effect):
                    if not positive:
                        continue
                    ends = []
                    for t in (atom.src, atom.dst):
                        if t in r.rhs.nodes:
                            ends.append(post_types(t))
                        elif t in qtypes:
                            ends.append(reach_types(qtypes[t]))
                        else:
                            ends.append(all_types)
                    for a in ends[0]:
                        for b in ends[1]:
                            produced.append((("L", atom.label, a, b), base, (r.name, "link", None)))
            for a in r.activates:
                produced.append((("A", a), base, (r.name, "activate", None)))
        for f, c, how in produced:
            if c < best.get(f, (inf,))[0] - 1e-9:
                best[f] = (c, how)
                changed = True
            if c < cost.get(f, inf) - 1e-9:
                if f not in cost and f[0] == "L":
                    links_by_label.setdefault(f[1], set()).add(f)
                cost[f] = c
                changed = True

    m = comp.mission
    nodes = m.pattern.nodes
    if not all(reach_types(n.type) for n in nodes.values()):
        return False, {}
    if not all(link_cands(l.label, nodes[l.src].type, nodes[l.dst].type) for l in m.pattern.positive):
        return False, {}

    # Relaxed plan, backwards from the mission along each goal's best (h_max)
    # producer.  A type goal (T, k) asks for k distinct symbols matching T (the
    # mission's nodes of type T, or a rule's LHS nodes of type T), less those
    # the world already has.
    world_count: dict[str, int] = {}
    for t in start.types.values():
        world_count[t] = world_count.get(t, 0) + 1
    firings: dict[str, int] = {}

    def type_goals(pattern_nodes) -> list[tuple]:
        count: dict[str, int] = {}
        for n in pattern_nodes:
            count[n.type] = count.get(n.type, 0) + 1
        return [("T", t, k) for t, k in count.items()]

    def use(name: str, times: int = 1) -> None:
        firings[name] = max(firings.get(name, 0), times)
        r = comp.g.rules[name]
        todo.extend(type_goals(r.lhs.nodes.values()))
        todo.extend(("L", l.label, r.lhs.nodes[l.src].type, r.lhs.nodes[l.dst].type) for l in r.lhs.positive)
        if r.needs_activation and name not in parts:
            todo.append(("A", name))

    # A mission variable no single world symbol can play (given its links to
    # constants and to neighbours of the right types) must be made: its link
    # goals are pursued even where the world has a link of the same types.
    fresh = {v for v in m.variables if not _world_can_play(comp, v)}
    todo: list[tuple] = type_goals(nodes.values())
    todo += [("L", l.label, nodes[l.src].type, nodes[l.dst].type, l.src in fresh or l.dst in fresh)
             for l in m.pattern.positive]
    seen = set()
    while todo:
        goal = todo.pop()
        if goal in seen:
            continue
        seen.add(goal)
        if goal[0] == "T":
            _, typ, k = goal
            desc = th.descendants(typ)
            need = k - sum(world_count.get(c, 0) for c in desc)
            made = sorted((best[("T", c)][0], c) for c in desc if ("T", c) in best)
            if need <= 0 or not made:
                continue
            name, how, v = best[("T", made[0][1])][1]
            r = comp.g.rules[name]
            if how == "create":
                per = sum(1 for u in r.created if r.rhs.nodes[u].type in desc)
                use(name, -(-need // per))
            else:  # retyped: the symbols had the node's LHS type before
                use(name, need)
                todo.append(("T", r.lhs.nodes[v].type, need))
        elif goal[0] == "L":
            cands = link_cands(goal[1], goal[2], goal[3])
            made = sorted((best[f][0], f) for f in cands if f in best)
            forced = len(goal) > 4 and goal[4]
            if (not forced and any(f in world for f in cands)) or not made:
                continue
            name, how, src = best[made[0][1]][1]
            use(name)
            if how == "move":
                todo.append(src)
        elif goal in best:  # activation
            use(best[goal][1][0])
    instances = {name: n for name, n in firings.items() if comp.g.rules[name].created and name in applicable}
    return True, instances


def _world_can_play(comp: _Compiler, var: str) -> bool:
    """Whether some world symbol matches mission variable ``var``'s type and
    each of its links (to the constant, or to some symbol of the other end's
    type)."""
    m, th, st = comp.mission, comp.th, comp.start
    nodes, consts = m.pattern.nodes, m.constants
    allowed = th.descendants(nodes[var].type)

    def ends(name, sym_of_var):
        if name == var:
            return [sym_of_var]
        if name in consts:
            return [consts[name]]
        ok = th.descendants(nodes[name].type)
        return [i for i, t in st.types.items() if t in ok]

    for s, t in st.types.items():
        if t not in allowed:
            continue
        good = True
        for l in m.pattern.positive:
            if var not in (l.src, l.dst):
                continue
            if not any((a, b, l.label) in st.links for a in ends(l.src, s) for b in ends(l.dst, s)):
                good = False
                break
        if good:
            return True
    return False


# -- entry points ----------------------------------------------------------------------

def compile_pddl(grammar: Grammar, world: WorldModel | State, mission: Mission,
                 pool: int | None = None) -> PddlTask:
    """Compile to PDDL.  ``pool``: number of spare objects for created symbols
    (default: the relaxed estimate of the module docstring)."""
    return _Compiler(grammar, world, mission).compile(pool)


def estimate_pool(grammar: Grammar, world: WorldModel | State, mission: Mission) -> dict[str, int]:
    """The default pool: how many times each creating rule may fire (see the
    module docstring)."""
    return relaxed_analysis(_Compiler(grammar, world, mission))[1]
