"""The phases, in order: select the rules, size the pool (relaxed analysis),
name the vocabulary, encode the actions as data, write the text."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..grammar import Grammar, Mission
from ..model import WorldModel
from ..state import State
from .actions import Action
from .combos import IDLE, encode_combo
from .conditions import TRUE, Atom, Condition
from .costs import Costs, costs
from .formulas import Formulas
from .goal import ACHIEVED, encode_mission
from .names import domain_name
from .pool import PoolObjects, declarations, instances, pool_objects
from .relaxed import relaxed_analysis
from .rules import encode_rule
from .select import Selection, select
from .task import ActionInfo, PddlTask
from .vocabulary import Vocabulary, natural, obj, world_objects
from .writer import Domain, Problem, domain_text, problem_text


def compile_pddl(grammar: Grammar, world: WorldModel | State, mission: Mission,
                 pool: int | dict[str, int] | None = None) -> PddlTask:
    """Compile to PDDL.  ``pool``: instances for created symbols, for every
    creating rule (an int) or per rule (a dict); default: the relaxed
    estimate (``agm.pddl.relaxed``)."""
    sel = select(grammar, world, mission)
    vocab = Vocabulary(sel)
    relaxed = relaxed_analysis(sel)
    sizes = instances(pool, relaxed.instances, sel.creating)
    cost = costs(sel)
    encoded = _encode(sel, vocab, cost)
    objects = world_objects(sel, vocab, encoded.formulas.constants)
    spare = pool_objects(grammar, vocab.pools, sizes)
    dom = domain_name(grammar.name)
    constants = encoded.formulas.constants
    domain = domain_text(Domain(
        name=dom, grammar_name=grammar.name, constants=sorted((obj(s) for s in constants), key=natural),
        predicates=_predicates(sel, vocab, encoded), actions=encoded.actions, goal=encoded.goal,
        action_costs=cost.action_costs, scale=cost.scale))
    problem = problem_text(Problem(
        domain=dom, objects=[o for o in sorted(objects, key=natural) if objects[o] not in constants] + spare.objects,
        init=_init(sel, vocab, objects, spare, encoded), goal=encoded.goal, action_costs=cost.action_costs))
    return PddlTask(
        domain, problem, pool=len(spare.objects), instances=sizes, estimated=relaxed.instances,
        base_id=sel.base_id, cost_scale=cost.scale, action_costs=cost.action_costs, can_create=bool(sel.creating),
        relaxed_reachable=relaxed.reachable, actions={a.name: a.info for a in encoded.actions}, objects=objects,
        pool_objects=spare.objects, combos={c.name: c.hierarchical for c in sel.combos},
        hierarchical={r.name: r.hierarchical for r in sel.rules}, created_counts=sel.creating)


def estimate_pool(grammar: Grammar, world: WorldModel | State, mission: Mission) -> dict[str, int]:
    """The default pool: how many times each creating rule may fire
    (``agm.pddl.relaxed``)."""
    sel = select(grammar, world, mission)
    Vocabulary(sel)  # refuses what compile_pddl refuses
    return relaxed_analysis(sel).instances


@dataclass
class Encoded:
    formulas: Formulas
    actions: list[Action] = field(default_factory=list)
    predicates: list[Atom] = field(default_factory=list)  # the combos' own
    goal: Condition = TRUE  # the mission's, set once the actions are encoded
    idle: bool = False      # the combo lock is used
    achieve: bool = False   # the goal is the achieve-mission action's


def _encode(sel: Selection, vocab: Vocabulary, cost: Costs) -> Encoded:
    """Every action: the rules, the combos, the mission."""
    out = Encoded(Formulas(vocab), idle=bool(sel.combos))
    for r in sel.rules:
        body = encode_rule(r, out.formulas)
        pre = [IDLE, *body.pre] if out.idle else body.pre
        info = ActionInfo("rule", r.name, [v for v, _ in body.params], created=list(r.created))
        out.actions.append(Action(vocab.action_name[r.name], info, body.params, pre, body.eff, cost.of[r.name]))
    for c in sel.combos:
        combo = encode_combo(c, cost.of[c.name], out.formulas, sel.grammar)
        out.actions += combo.actions
        out.predicates += combo.predicates
    achieve, out.goal = encode_mission(sel.mission, out.formulas, out.idle)
    if achieve is not None:
        out.actions.append(achieve)
        out.achieve = True
    return out


def _predicates(sel: Selection, vocab: Vocabulary, encoded: Encoded) -> list[Atom]:
    preds = [Atom(p, ("?x",)) for p in sorted(vocab.type_pred.values())]
    preds += [Atom(p, ("?src", "?dst")) for p in sorted(vocab.link_pred.values())]
    preds += declarations(sel.creating, vocab.pools)
    preds += [Atom(p) for p in sorted(vocab.activated_pred.values())]
    if vocab.alive:
        preds.append(Atom("alive", ("?x",)))
    preds += encoded.predicates + ([IDLE] if encoded.idle else [])
    return preds + ([ACHIEVED] if encoded.achieve else [])


def _init(sel: Selection, vocab: Vocabulary, objects: dict[str, int], spare: PoolObjects,
          encoded: Encoded) -> list[Atom]:
    start = sel.start
    init = [Atom(vocab.type_pred[t], (o,)) for o in sorted(objects, key=natural)
            for t in sorted(vocab.preds_of(start.types[objects[o]]))]
    init += [Atom(vocab.link_pred[l], (obj(s), obj(d))) for s, d, l in sorted(start.links)
             if l in vocab.link_pred and obj(s) in objects and obj(d) in objects]
    init += [Atom("alive", (obj(c),)) for c in sorted(vocab.alive)]
    init += spare.init
    return init + ([IDLE] if encoded.idle else [])
