"""The planner service's core, without transport: plan and verify requests in,
protocol messages out, and the rule that a request for a model version older
than the newest one seen is cancelled (its search gets a threading.Event that
is set as soon as a newer version is seen, by a model broadcast or a newer
request).  services/planner/service.py wires it to Zenoh.

Requests are not trusted to say what is current: a request may move the
newest version only one past the newest version known (broadcast or asked
for; the executive may ask for a plan before its broadcast arrives here), so a
request claiming a version far ahead cannot cancel every later real one.  A time limit that is not a
positive finite number is an error reply, not an endless search.
"""

from __future__ import annotations

import logging
import math
import threading

from agm.aggl import GrammarError
from agm.grammar import Grammar
from agm.mission import MissionError
from agm.model import WorldModel
from agm.plans import Status
from agm.runtime.planning import make_plan, pose_mission, verify_proposal
from agm.runtime.protocol import PlanMsg
from agm.verify import Verifier, VerifyResult

log = logging.getLogger("agm.planner")


class PlannerCore:
    def __init__(self, grammar: Grammar, name: str):
        self.grammar, self.name = grammar, name
        self.verifier = Verifier(grammar)
        self.verify_lock = threading.Lock()       # the verifier keeps per-call caches
        self.lock = threading.Lock()
        self.latest = -1                          # newest model version seen
        self.jobs: dict[int, list[threading.Event]] = {}

    def model_seen(self, version: int, broadcast: bool = True) -> None:
        """A model version exists (a broadcast, or a request: ``broadcast``
        False, trusted up to one past the newest version known): cancel every
        search for an older one."""
        with self.lock:
            if not broadcast:
                version = min(version, self.latest + 1)
            self.latest = max(self.latest, version)
            for v in [v for v in self.jobs if v < self.latest]:
                for ev in self.jobs.pop(v):
                    log.info("cancelling planning for v%d: the model is at v%d", v, self.latest)
                    ev.set()

    def plan(self, model: WorldModel, mission_text: str, mode: str = "optimal",
             time_limit: float | None = None) -> PlanMsg:
        """Plan ``mission_text`` from ``model``; cancelled when a newer model
        version is seen before or during the search; a bad mission is an
        ``error`` reply naming why."""
        if time_limit is not None and not (math.isfinite(time_limit) and time_limit > 0):
            return PlanMsg(Status.ERROR, message=f"time_limit must be a positive number of seconds, "
                                                 f"got {time_limit!r}", model_version=model.version,
                           planner=self.name)
        self.model_seen(model.version, broadcast=False)
        cancel = threading.Event()
        with self.lock:
            if model.version < self.latest:
                cancel.set()
            self.jobs.setdefault(model.version, []).append(cancel)
        try:
            if cancel.is_set():
                return PlanMsg(Status.CANCELLED, message=f"model is at v{self.latest}",
                               model_version=model.version, planner=self.name)
            start, goal = pose_mission(self.grammar, model, mission_text)
            return make_plan(self.grammar, model, goal, mode, time_limit, cancel, self.name, start)
        except (GrammarError, MissionError) as e:
            return PlanMsg(Status.ERROR, message=str(e), model_version=model.version, planner=self.name)
        finally:
            with self.lock:
                evs = self.jobs.get(model.version, [])
                if cancel in evs:
                    evs.remove(cancel)
                if not evs:
                    self.jobs.pop(model.version, None)

    def verify(self, current: WorldModel, proposed: WorldModel, time_limit: float = 1.0) -> VerifyResult:
        with self.verify_lock:
            return verify_proposal(self.verifier, current, proposed, time_limit)
