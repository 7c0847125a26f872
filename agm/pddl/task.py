"""The compiled task, and how its plans map back to grammar steps."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from ..plans import Step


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
        mapper = _PlanMapper(self)
        for name, args in plan:
            mapper.step(name, args)
        return mapper.steps

    def write(self, directory: str | os.PathLike[str]) -> tuple[str, str]:
        d = os.fspath(directory)
        dp, pp = os.path.join(d, "domain.pddl"), os.path.join(d, "problem.pddl")
        with open(dp, "w") as f:
            f.write(self.domain)
        with open(pp, "w") as f:
            f.write(self.problem)
        return dp, pp


class _PlanMapper:
    """Walks a plan: gives created objects their ids and folds each combo's
    actions (begin, parts, end) into one step."""

    def __init__(self, task: PddlTask):
        self.task = task
        self.steps: list[Step] = []
        self.ids = dict(task.objects)
        self.next_id = task.base_id
        self.combo_params: dict[str, int] | None = None
        self.combo_name: str | None = None

    def step(self, name: str, args: list[str]) -> None:
        info = self.task.actions.get(name.lower())
        if info is None:
            raise KeyError(f"plan uses unknown action '{name}'")
        if len(args) != len(info.params):
            raise ValueError(f"action {name} has {len(args)} arguments, expected {len(info.params)}")
        binding = self._bind(name, info, [a.lower() for a in args])
        rule = info.rule
        if rule is None:  # the mission's action (kind goal): no step
            return
        if info.kind == "rule":
            self.steps.append(Step(rule, binding, self.task.hierarchical.get(rule, False)))
        elif info.kind == "combo-begin":
            self.combo_params, self.combo_name = {}, rule
        elif info.kind == "combo-part":
            assert self.combo_params is not None and self.combo_name == rule
            self.combo_params.update({f"{info.alias}.{v}": s for v, s in binding.items()})
        elif info.kind == "combo-end":
            assert self.combo_params is not None and self.combo_name == rule
            self.steps.append(Step(rule, self.combo_params, self.task.combos.get(rule, False)))
            self.combo_params = self.combo_name = None

    def _bind(self, name: str, info: ActionInfo, args: list[str]) -> dict[str, int]:
        arg_of = dict(zip(info.params, args))
        for v in info.created:
            if arg_of[v] in self.ids:
                raise ValueError(f"action {name} creates '{arg_of[v]}', which already exists")
            self.ids[arg_of[v]] = self.next_id
            self.next_id += 1
        try:
            return {v: self.ids[a] for v, a in zip(info.params, args)}
        except KeyError as e:
            raise ValueError(f"action {name} uses object {e} before it is created") from None
