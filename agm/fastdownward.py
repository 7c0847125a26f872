"""Plan with Fast Downward on the PDDL export (``agm.pddl``) and map the plan back.

``solve(grammar, world, mission, mode)`` compiles the task, runs Fast Downward
(from the ``up-fast-downward`` package, with this interpreter) in a temporary
directory, parses ``sas_plan`` and returns a ``FDResult`` whose steps are
``agm.plans.Step``s with the symbol ids the native planner would give: the
k-th symbol a plan creates gets the world's largest id + k.  The mapped plan
is then replayed with ``agm.rewrite.Engine`` from the world and the mission
checked on the result; a failure raises ``PlanMappingError`` (a compiler bug).

Search configurations.  Fast Downward runs in two phases so the search can
fit the translated task:

* ``optimal``: ``astar(lmcut())``.  LM-cut supports neither conditional
  effects nor axioms, so when the translated task has conditional effects
  (``effect{}`` with ``when``/``forall`` whose conditions are not static)
  ``astar(hmax())`` is used, and with axioms (a universal quantifier in a
  precondition) ``astar(blind())``; both are admissible there.
* ``fast``: ``--alias lama-first`` (greedy, plans not necessarily optimal).

Pool rule.  The task is compiled with the pool of ``agm.pddl`` (the relaxed
estimate, or ``pool=``).  If Fast Downward proves it unsolvable, the task can
create symbols, and the mission is reachable in the delete relaxation (so a
bigger pool might help), every creating rule's pool is doubled (``max(1, 2n)``
instances, so rules the estimate left out get one) and Fast Downward runs
again, until a plan is found, no pool can grow (``max_instances`` per rule,
default 32) or the time limit is reached.  The result reports the final pool
(``pool``: objects, ``task.instances``: per rule), every attempt
(``attempts``) and the total wall time (``seconds``: compilation, every
translator and search process, mapping and replay).  An optimal plan is
optimal among the plans that fire each creating rule at most as often as its
pool allows; the native planner has no such bound, so a cheaper plan that
creates more symbols can in principle exist.

Hierarchical rules plan as single actions and are not decomposed here (their
steps come back with ``hierarchical=True``), so costs compare with the native
planner's only for grammars without them.
"""

from __future__ import annotations

import importlib.util
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from typing import Any, TypedDict

from .grammar import Grammar, Mission
from .mission import Goal, pose
from .model import WorldModel
from .pddl import PddlTask, UnsupportedFeature, compile_pddl
from .plans import PlanResult, Status, Step
from .rewrite import Engine
from .state import State

__all__ = ["FDResult", "PlanMappingError", "FastDownwardError", "FastDownwardMissing", "solve",
           "find_fast_downward"]


class PlanMappingError(RuntimeError):
    """The plan Fast Downward found does not replay to the mission: a compiler bug."""


class FastDownwardError(RuntimeError):
    """Fast Downward failed (crash, out of memory, input error)."""


class FastDownwardMissing(FastDownwardError):
    """Fast Downward is not installed (the ``fd`` extra) and AGM_FAST_DOWNWARD is not set."""


# A plan as Fast Downward writes it: (action name, arguments) per step.
PddlPlan = list[tuple[str, list[str]]]


class Phases(TypedDict, total=False):
    """Wall times of an attempt's Fast Downward processes, those that ran."""
    translate_s: float
    search_s: float


class Attempt(Phases):
    """One Fast Downward run of ``solve`` (``FDResult.attempts``)."""
    pool: int
    instances: dict[str, int]
    status: str
    seconds: float
    search: str


@dataclass
class FDResult(PlanResult):
    """A PlanResult with what Fast Downward adds: the pool of the final attempt,
    its search configuration, the PDDL cost and every attempt."""

    pool: int = 0              # pool size of the final attempt
    search: str = ""           # Fast Downward search configuration of the final attempt
    pddl_cost: int | None = None  # the plan cost Fast Downward reports (scaled)
    attempts: list[Attempt] = field(default_factory=list)
    task: PddlTask | None = field(default=None, repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {**super().to_dict(), "pool": self.pool, "search": self.search, "attempts": list(self.attempts)}


def find_fast_downward() -> str:
    """Path of ``fast-downward.py``: ``$AGM_FAST_DOWNWARD`` or the one shipped
    with the ``up-fast-downward`` package (located without importing it)."""
    env = os.environ.get("AGM_FAST_DOWNWARD")
    if env:
        return env
    spec = importlib.util.find_spec("up_fast_downward")
    if spec is None or not spec.submodule_search_locations:
        raise FastDownwardMissing("Fast Downward not found: pip install 'agm-robotics[fd]' (up-fast-downward), "
                                  "or set AGM_FAST_DOWNWARD")
    path = os.path.join(list(spec.submodule_search_locations)[0], "downward", "fast-downward.py")
    if not os.path.isfile(path):
        raise FastDownwardError(f"Fast Downward driver missing at {path}")
    return path


# Seconds the translator may spend synthesising invariants (mutexes); they only
# make the SAS+ encoding tighter, and the combo encoding can make it slow.
INVARIANT_TIME = 1

# Fast Downward exit codes (driver/returncodes.py).
_UNSOLVABLE = {10, 11, 12}
_TIMEOUT = {21, 23, 24}
_MEMORY = {20, 22}


def _run(cmd: list[str], cwd: str, timeout: float | None) -> tuple[int | None, str]:
    """Run a command in its own process group; rc None on timeout.

    The wait blocks, and a timer kills the group at the time limit:
    ``Popen.wait(timeout)`` polls instead, sleeping up to 50 ms between polls,
    which a run of a fraction of a second would pay as latency."""
    with open(os.path.join(cwd, "fd.log"), "a+") as log:
        start = log.tell()
        proc = subprocess.Popen(cmd, cwd=cwd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        expired = threading.Event()

        def kill() -> None:
            expired.set()
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        timer = None if timeout is None else threading.Timer(max(timeout, 0.0), kill)
        if timer is not None:
            timer.daemon = True
            timer.start()
        try:
            rc: int | None = proc.wait()
        finally:
            if timer is not None:
                timer.cancel()
        if expired.is_set() and rc is not None and rc < 0:  # (killed by the timer, not done before it fired)
            rc = None
        log.seek(start)
        return rc, log.read()


def sas_features(path: str) -> tuple[bool, bool]:
    """(has conditional effects, has axioms) of a translated SAS+ task."""
    cond = False
    with open(path) as f:
        lines = f.read().split("\n")
    i, n = 0, len(lines)
    axioms = False
    while i < n:
        line = lines[i]
        if line == "begin_operator":
            i += 2
            npre = int(lines[i])
            i += npre + 1
            neff = int(lines[i])
            for k in range(neff):
                if int(lines[i + 1 + k].split()[0]) > 0:
                    cond = True
            i += neff + 1
        elif line == "begin_rule":
            axioms = True
            break
        i += 1
    return cond, axioms


def _parse_plan(path: str) -> tuple[PddlPlan, int | None]:
    acts, cost = [], None
    with open(path) as f:
        for line in f:
            line = line.strip()
            if line.startswith(";"):
                m = re.search(r"cost\s*=\s*(\d+)", line)
                if m:
                    cost = int(m.group(1))
                continue
            if line.startswith("("):
                parts = line.strip("()").split()
                acts.append((parts[0], parts[1:]))
    return acts, cost


def _attempt(task: PddlTask, mode: str, deadline: float | None, keep_dir: str | None, search: str | None,
             phases: Phases) -> tuple[Status, PddlPlan, int | None, str, str, float]:
    """One Fast Downward run: (status, plan actions, pddl cost, search config, message, seconds);
    ``phases`` receives the translator's and the search's wall times."""
    fd = find_fast_downward()
    t0 = time.perf_counter()
    tmp = None
    if keep_dir:
        os.makedirs(keep_dir, exist_ok=True)
        wd = keep_dir
    else:
        tmp = tempfile.TemporaryDirectory(prefix="agm-fd-")
        wd = tmp.name
    try:
        for name in ("sas_plan", "output.sas", "fd.log"):
            p = os.path.join(wd, name)
            if os.path.exists(p):
                os.remove(p)
        dp, pp = task.write(wd)

        def left() -> float | None:
            return None if deadline is None else max(0.1, deadline - time.perf_counter())

        if deadline is not None and time.perf_counter() >= deadline:
            return Status.TIMEOUT, [], None, "", "the time limit was reached", 0.0
        t1 = time.perf_counter()
        rc, log = _run([sys.executable, fd, "--translate", dp, pp, "--translate-options",
                        "--invariant-generation-max-time", str(INVARIANT_TIME)], wd, left())
        phases["translate_s"] = time.perf_counter() - t1
        if rc is None:
            return Status.TIMEOUT, [], None, "", "time limit reached in the translator", time.perf_counter() - t0
        if rc in _UNSOLVABLE:
            return (Status.UNSOLVABLE, [], None, "", "the translator proved the task unsolvable",
                    time.perf_counter() - t0)
        if rc in _TIMEOUT:
            return Status.TIMEOUT, [], None, "", "time limit reached in the translator", time.perf_counter() - t0
        if rc != 0 or not os.path.exists(os.path.join(wd, "output.sas")):
            raise FastDownwardError(f"Fast Downward translator failed (exit {rc}):\n{log[-3000:]}")
        cond, axioms = sas_features(os.path.join(wd, "output.sas"))
        if search is not None:
            config = ["--search", search]
        elif mode == "fast":
            config = ["--alias", "lama-first"]
        elif axioms:
            config = ["--search", "astar(blind())"]
        elif cond:
            config = ["--search", "astar(hmax())"]
        else:
            config = ["--search", "astar(lmcut())"]
        if config[0] == "--alias":
            cmd = [sys.executable, fd, *config, "output.sas"]
        else:
            cmd = [sys.executable, fd, "output.sas", *config]
        label = " ".join(config)
        if deadline is not None and time.perf_counter() >= deadline:
            return Status.TIMEOUT, [], None, label, "the time limit was reached", time.perf_counter() - t0
        t1 = time.perf_counter()
        rc, log = _run(cmd, wd, left())
        phases["search_s"] = time.perf_counter() - t1
        secs = time.perf_counter() - t0
        if rc is None or rc in _TIMEOUT:
            return Status.TIMEOUT, [], None, label, "the time limit was reached in the search", secs
        if rc in _UNSOLVABLE:
            msg = "search space exhausted" if rc == 11 else "search ended without a plan (incomplete search)"
            return Status.UNSOLVABLE, [], None, label, msg, secs
        if rc == 34:
            return Status.UNSUPPORTED, [], None, label, "search configuration unsupported:\n" + log[-1500:], secs
        if rc in _MEMORY:
            raise FastDownwardError(f"Fast Downward ran out of memory (exit {rc})")
        plan_path = os.path.join(wd, "sas_plan")
        if rc not in (0, 1, 2, 3) or not os.path.exists(plan_path):
            raise FastDownwardError(f"Fast Downward search failed (exit {rc}):\n{log[-3000:]}")
        acts, cost = _parse_plan(plan_path)
        return Status.SOLVED, acts, cost, label, "", secs
    finally:
        if tmp is not None:
            tmp.cleanup()


def solve(grammar: Grammar, world: WorldModel | State, mission: Mission | Goal, mode: str = "optimal",
          time_limit: float | None = None, pool: int | dict[str, int] | None = None, max_instances: int = 32,
          search: str | None = None, keep_dir: str | None = None) -> FDResult:
    """Plan with Fast Downward.  ``mode``: ``optimal`` or ``fast`` (see the
    module docstring); ``time_limit``: seconds for everything, retries
    included; ``pool``: the initial pool, as for ``agm.pddl.compile_pddl``
    (default: the relaxed estimate); ``max_instances``: cap of the doubling;
    ``search``: a Fast Downward search string overriding the mode's;
    ``keep_dir``: keep the PDDL, SAS and log files there.  A bad mission raises
    ``agm.mission.MissionError`` like the native planner; a grammar the
    compiler cannot express gives status ``unsupported``."""
    if mode not in ("optimal", "fast"):
        raise ValueError(f"unknown planning mode '{mode}' (use 'optimal' or 'fast')")
    t0 = time.perf_counter()
    deadline = None if time_limit is None else t0 + time_limit
    start = world if isinstance(world, State) else State.from_model(world)
    goal = pose(grammar, mission, start)
    try:
        task = compile_pddl(grammar, start, goal.mission, pool)
    except UnsupportedFeature as e:
        return FDResult(Status.UNSUPPORTED, seconds=time.perf_counter() - t0, message=str(e))
    attempts: list[Attempt] = []
    while True:
        phases: Phases = {}
        status, acts, pcost, label, msg, secs = _attempt(task, mode, deadline, keep_dir, search, phases)
        attempts.append({"pool": task.pool, "instances": dict(task.instances), "status": status.value,
                         "seconds": secs, **phases, "search": label})
        if (status is Status.UNSOLVABLE and task.pool_limited
                and (deadline is None or time.perf_counter() < deadline)):
            bigger = {r: min(max_instances, max(1, 2 * n)) for r, n in task.instances.items()}
            if bigger != task.instances:
                task = compile_pddl(grammar, start, goal.mission, bigger)
                continue
        break
    result = FDResult(status, pool=task.pool, search=label, message=msg, pddl_cost=pcost, attempts=attempts,
                      task=task)
    if status is Status.UNSOLVABLE and task.pool_limited:
        result.message = (f"{msg}; no plan in which each creating rule fires at most as often as its pool "
                          f"allows ({task.instances})")
    if status is Status.SOLVED:
        try:
            result.steps = task.map_plan(acts)
        except (KeyError, ValueError, AssertionError) as e:
            raise PlanMappingError(f"the Fast Downward plan cannot be mapped back: {e}") from e
        result.cost = _check(grammar, start, goal, task, acts, result.steps, pcost)
    result.seconds = time.perf_counter() - t0
    return result


def _replay_step(engine: Engine, state: State, step: Step) -> State:
    """``Engine.apply_step``, except that a combo step must match an
    application exactly: ``apply_step`` accepts any application whose
    bindings include the step's, which replays a step that skipped an
    optional part as one that applies it."""
    if step.rule in engine.combos:
        # dedupe=False: an application reaching a state already yielded under
        # other bindings must still be found by its own bindings.
        for b, nxt in engine.combo_applications(engine.combos[step.rule], state, dedupe=False):
            if b == step.params:
                return nxt
        raise ValueError(f"combo step {step} does not apply")
    return engine.apply_step(state, step)


def _check(grammar: Grammar, start: State, goal: Goal, task: PddlTask, acts: PddlPlan, steps: list[Step],
           pcost: int | None) -> float:
    """Replay the mapped plan natively; return its cost."""
    engine = Engine(grammar)
    state = start
    for i, step in enumerate(steps):
        try:
            state = _replay_step(engine, state, step)
        except ValueError as e:
            raise PlanMappingError(f"step {i + 1} ({step}) of the Fast Downward plan does not replay: {e}") from e
    if not goal(state):
        raise PlanMappingError("the Fast Downward plan replays but does not achieve the mission")
    cost = sum(grammar.rules[s.rule].plan_cost for s in steps)
    if task.action_costs and pcost is not None:
        expect = sum(round(grammar.rules[s.rule].plan_cost * task.cost_scale) for s in steps)
        if expect != pcost:
            raise PlanMappingError(f"Fast Downward reports cost {pcost}, the mapped plan costs {expect} "
                                   f"(scale {task.cost_scale})")
    return cost
