"""The relaxed analysis that sizes the default pool (``estimate_pool``),
"no larger than the mission can need":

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
reports the pool-limited task unsolvable (see there).

Facts are tagged tuples, as in ``agm.heuristic``: ``("T", type)``,
``("L", label, src type, dst type)``, ``("A", rule)``.  A producer is
``(rule, how, detail)``, ``how`` one of create / retype / move / link /
activate.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Literal

from .. import formula as F
from ..grammar import PatternNode, Rule
from .select import Selection, plain_rule

TypeFact = tuple[Literal["T"], str]              # some symbol of this concrete type
LinkFact = tuple[Literal["L"], str, str, str]    # some link: label, src type, dst type
ActivationFact = tuple[Literal["A"], str]        # the rule is activated
Fact = TypeFact | LinkFact | ActivationFact
Producer = (tuple[str, Literal["create", "retype"], str]  # (rule name, how, the created or retyped variable)
            | tuple[str, Literal["move"], LinkFact]       # the link fact a retyping copies
            | tuple[str, Literal["link", "activate"], None])
Produced = tuple[Fact, float, Producer]
# RelaxedPlan's goals: k symbols of a type, a link (with, for a mission link,
# whether it must be made), an activation.
TypeGoal = tuple[Literal["T"], str, int]
MissionLinkGoal = tuple[Literal["L"], str, str, str, bool]
Goal = TypeGoal | LinkFact | MissionLinkGoal | ActivationFact
_EPS = 1e-9
_MAX_ROUNDS = 10000


@dataclass
class RelaxedAnalysis:
    reachable: bool                 # the mission is reachable in the delete relaxation
    instances: dict[str, int]       # the estimated pool: instances per creating rule
    cost: dict[Fact, float] = field(default_factory=dict)  # h_max of every reachable fact
    applicable: set[str] = field(default_factory=set)      # rules that apply in the relaxation


def relaxed_analysis(sel: Selection) -> RelaxedAnalysis:
    """See the module docstring."""
    reach = Reachability(sel)
    reach.run()
    m = sel.mission
    nodes = m.pattern.nodes
    reachable = (all(reach.types_matching(n.type) for n in nodes.values())
                 and all(reach.links_matching(l.label, nodes[l.src].type, nodes[l.dst].type)
                         for l in m.pattern.positive))
    if not reachable:
        return RelaxedAnalysis(False, {}, reach.cost, reach.applicable)
    firings = RelaxedPlan(sel, reach).firings()
    instances = {name: n for name, n in firings.items()
                 if plain_rule(sel.grammar, name).created and name in reach.applicable}
    return RelaxedAnalysis(True, instances, reach.cost, reach.applicable)


class Reachability:
    """Step 1: h_max of every reachable fact and its cheapest producer."""

    def __init__(self, sel: Selection):
        self.th = sel.types
        self.rules = sel.plain
        self.free_parts = sel.combo_parts  # no dormant check inside combos
        start = sel.start
        self.cost: dict[Fact, float] = {("T", t): 0.0 for t in start.types.values()}
        for s, d, l in start.links:
            self.cost[("L", l, start.types[s], start.types[d])] = 0.0
        self.world = set(self.cost)
        self.best: dict[Fact, tuple[float, Producer]] = {}
        self.links_by_label: dict[str, set[LinkFact]] = {}
        for f in self.cost:
            if f[0] == "L":
                self.links_by_label.setdefault(f[1], set()).add(f)
        self.applicable: set[str] = set()

    def types_matching(self, t: str) -> list[str]:
        """Reachable concrete types a node of type ``t`` matches, cheapest first."""
        cost = self.cost
        return sorted((c for c in self.th.descendants(t) if ("T", c) in cost), key=lambda c: (cost[("T", c)], c))

    def links_matching(self, label: str, ts: str, td: str) -> list[LinkFact]:
        ds, dd = self.th.descendants(ts), self.th.descendants(td)
        return sorted((f for f in self.links_by_label.get(label, ()) if f[2] in ds and f[3] in dd),
                      key=lambda f: (self.cost[f], f))

    def run(self) -> None:
        changed, rounds = True, 0
        while changed and rounds < _MAX_ROUNDS:
            rounds += 1
            all_types = sorted(f[1] for f in self.cost if f[0] == "T")
            produced: list[Produced] = []
            for r in self.rules:
                produced += self._fire(r, all_types)
            changed = self._record(produced)

    def _record(self, produced: list[Produced]) -> bool:
        changed = False
        for f, c, how in produced:
            if c < self.best.get(f, (math.inf,))[0] - _EPS:
                self.best[f] = (c, how)
                changed = True
            if c < self.cost.get(f, math.inf) - _EPS:
                if f not in self.cost and f[0] == "L":
                    self.links_by_label.setdefault(f[1], set()).add(f)
                self.cost[f] = c
                changed = True
        return changed

    def _match(self, r: Rule) -> tuple[dict[str, list[str]], float] | None:
        """Each LHS node's candidate types and the h_max of the rule's
        preconditions, or None if it does not apply yet."""
        cands, pre_cost = {}, 0.0
        for v, n in r.lhs.nodes.items():
            cands[v] = self.types_matching(n.type)
            if not cands[v]:
                return None
            pre_cost = max(pre_cost, self.cost[("T", cands[v][0])])
        for l in r.lhs.positive:
            c = self.links_matching(l.label, r.lhs.nodes[l.src].type, r.lhs.nodes[l.dst].type)
            if not c:
                return None
            pre_cost = max(pre_cost, self.cost[c[0]])
        if r.needs_activation and r.name not in self.free_parts:
            if ("A", r.name) not in self.cost:
                return None
            pre_cost = max(pre_cost, self.cost[("A", r.name)])
        return cands, pre_cost

    def _fire(self, r: Rule, all_types: list[str]) -> list[Produced]:
        """What applying ``r`` produces, with costs (nothing if it does not apply)."""
        matched = self._match(r)
        if matched is None:
            return []
        cands, pre_cost = matched
        self.applicable.add(r.name)
        base = pre_cost + r.plan_cost

        def post_types(v: str) -> list[str]:
            if v in r.created or v in r.retyped:
                return [r.rhs.nodes[v].type]
            return cands[v]

        out: list[Produced] = [(("T", r.rhs.nodes[v].type), base, (r.name, "create", v)) for v in r.created]
        for v, new_t in r.retyped.items():
            out.append((("T", new_t), base, (r.name, "retype", v)))
            out += self._moved_links(r, cands[v], new_t, pre_cost)
        for s, d, l in r.links_created:
            out += [(("L", l, a, b), base, (r.name, "link", None)) for a in post_types(s) for b in post_types(d)]
        if r.effect is not None:
            out += [(f, base, (r.name, "link", None)) for f in self._effect_links(r, r.effect, post_types, all_types)]
        out += [(("A", a), base, (r.name, "activate", None)) for a in r.activates]
        return out

    def _moved_links(self, r: Rule, old_types: list[str], new_t: str, pre_cost: float) -> list[Produced]:
        """Retyping copies every link fact of the old types to the new one."""
        out: list[Produced] = []
        for f in [f for f in self.cost if f[0] == "L"]:
            c = max(pre_cost, self.cost[f]) + r.plan_cost
            if f[2] in old_types:
                out.append((("L", f[1], new_t, f[3]), c, (r.name, "move", f)))
            if f[3] in old_types:
                out.append((("L", f[1], f[2], new_t), c, (r.name, "move", f)))
        return out

    def _effect_links(self, r: Rule, effect: F.Formula, post_types: Callable[[str], list[str]],
                      all_types: list[str]) -> list[LinkFact]:
        """Link facts the positive atoms of ``effect``, ``r``'s, may add."""
        qtypes = F.quantified_types(effect)
        out: list[LinkFact] = []
        for atom, positive in F.link_atoms(effect):
            if not positive:
                continue
            ends: list[list[str]] = []
            for t in (atom.src, atom.dst):
                if t in r.rhs.nodes:
                    ends.append(post_types(t))
                elif t in qtypes:
                    ends.append(self.types_matching(qtypes[t]))
                else:
                    ends.append(all_types)
            out += [("L", atom.label, a, b) for a in ends[0] for b in ends[1]]
        return out


class RelaxedPlan:
    """Steps 2 and 3: how often each rule fires in a relaxed plan for the
    mission, following each goal's cheapest producer backwards.  A goal is a
    fact, or ``("T", type, k)`` (k distinct symbols of the type), or a
    mission link ``("L", label, src, dst, forced)``."""

    def __init__(self, sel: Selection, reach: Reachability):
        self.sel, self.reach = sel, reach
        self.world_count: dict[str, int] = {}
        for t in sel.start.types.values():
            self.world_count[t] = self.world_count.get(t, 0) + 1
        self.fired: dict[str, int] = {}
        self.todo: list[Goal] = []
        self.seen: set[Goal] = set()

    def firings(self) -> dict[str, int]:
        m = self.sel.mission
        nodes = m.pattern.nodes
        # A mission variable no single world symbol can play (given its links to
        # constants and to neighbours of the right types) must be made: its link
        # goals are pursued even where the world has a link of the same types.
        fresh = {v for v in m.variables if not world_can_play(self.sel, v)}
        self.todo = [*_type_goals(nodes.values())]
        self.todo += [("L", l.label, nodes[l.src].type, nodes[l.dst].type, l.src in fresh or l.dst in fresh)
                      for l in m.pattern.positive]
        while self.todo:
            goal = self.todo.pop()
            if goal in self.seen:
                continue
            self.seen.add(goal)
            if goal[0] == "T":
                self._type_goal(*goal[1:])
            elif goal[0] == "L":
                self._link_goal(goal)
            elif goal in self.reach.best:  # activation
                self._use(self.reach.best[goal][1][0])
        return self.fired

    def _use(self, name: str, times: int = 1) -> None:
        self.fired[name] = max(self.fired.get(name, 0), times)
        r = plain_rule(self.sel.grammar, name)
        self.todo += _type_goals(r.lhs.nodes.values())
        self.todo += [("L", l.label, r.lhs.nodes[l.src].type, r.lhs.nodes[l.dst].type) for l in r.lhs.positive]
        if r.needs_activation and name not in self.reach.free_parts:
            self.todo.append(("A", name))

    def _type_goal(self, typ: str, k: int) -> None:
        best = self.reach.best
        desc = self.sel.types.descendants(typ)
        need = k - sum(self.world_count.get(c, 0) for c in desc)
        made = sorted((best[("T", c)][0], c) for c in desc if ("T", c) in best)
        if need <= 0 or not made:
            return
        producer = best[("T", made[0][1])][1]
        name = producer[0]
        r = plain_rule(self.sel.grammar, name)
        if producer[1] == "create":
            per = sum(1 for u in r.created if r.rhs.nodes[u].type in desc)
            self._use(name, -(-need // per))
        elif producer[1] == "retype":  # the symbols had the node's LHS type before
            self._use(name, need)
            self.todo.append(("T", r.lhs.nodes[producer[2]].type, need))

    def _link_goal(self, goal: LinkFact | MissionLinkGoal) -> None:
        best = self.reach.best
        cands = self.reach.links_matching(goal[1], goal[2], goal[3])
        made = sorted((best[f][0], f) for f in cands if f in best)
        forced = len(goal) > 4 and goal[4]
        if (not forced and any(f in self.reach.world for f in cands)) or not made:
            return
        producer = best[made[0][1]][1]
        self._use(producer[0])
        if producer[1] == "move":
            self.todo.append(producer[2])


def _type_goals(pattern_nodes: Iterable[PatternNode]) -> list[TypeGoal]:
    count: dict[str, int] = {}
    for n in pattern_nodes:
        count[n.type] = count.get(n.type, 0) + 1
    return [("T", t, k) for t, k in count.items()]


def world_can_play(sel: Selection, var: str) -> bool:
    """Whether some world symbol matches mission variable ``var``'s type and
    each of its links (to the constant, or to some symbol of the other end's
    type)."""
    m, th, st = sel.mission, sel.types, sel.start
    nodes, consts = m.pattern.nodes, m.constants
    links = [l for l in m.pattern.positive if var in (l.src, l.dst)]

    def ends(name: str, sym_of_var: int) -> list[int]:
        if name == var:
            return [sym_of_var]
        if name in consts:
            return [consts[name]]
        ok = th.descendants(nodes[name].type)
        return [i for i, t in st.types.items() if t in ok]

    def plays(s: int) -> bool:
        return all(any((a, b, l.label) in st.links for a in ends(l.src, s) for b in ends(l.dst, s))
                   for l in links)

    allowed = th.descendants(nodes[var].type)
    return any(t in allowed and plays(s) for s, t in st.types.items())
