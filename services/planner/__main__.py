"""The planner service: queryables ``planner/plan`` and ``planner/verify``.

A plan request for a model version that has since changed (a newer model was
published, or a newer request came) is cancelled: the search gets a
threading.Event that is set then, and the reply says ``cancelled``.
"""

import logging
import sys
import threading

from agm.aggl import GrammarError, load_grammar
from agm.mission import MissionError
from agm.runtime.protocol import (MALFORMED, PlanMsg, ProtocolError, decode_model, decode_plan_request,
                          decode_verify_request, encode_error, encode_plan, encode_verify_reply)
from agm.runtime.node import Node, query_payload
from agm.plans import Status
from agm.runtime.planning import make_plan, pose_mission, verify_proposal
from agm.runtime.service import service_main, spec_for
from agm.verify import Verifier

log = logging.getLogger("agm.planner")


class PlannerService:
    def __init__(self, node: Node, grammar, name: str):
        self.node, self.grammar, self.name = node, grammar, name
        self.verifier = Verifier(grammar)
        self.verify_lock = threading.Lock()
        self.lock = threading.Lock()
        self.latest = -1                              # newest model version seen
        self.jobs: dict[int, list[threading.Event]] = {}
        k = node.keys
        node.queryable(k.planner_plan, lambda q: self._spawn(self._plan, q))
        node.queryable(k.planner_verify, lambda q: self._spawn(self._verify, q))
        node.subscribe(k.model, self._on_model)

    def _spawn(self, fn, query):
        payload = query_payload(query)
        threading.Thread(target=fn, args=(query, payload), daemon=True).start()

    def _newer(self, version: int) -> None:
        with self.lock:
            self.latest = max(self.latest, version)
            for v in [v for v in self.jobs if v < self.latest]:
                for ev in self.jobs.pop(v):
                    log.info("cancelling planning for v%d: the model is at v%d", v, self.latest)
                    ev.set()

    def _on_model(self, sample) -> None:
        self._newer(decode_model(sample.payload.to_bytes()).version)

    def _plan(self, query, payload: bytes) -> None:
        k = self.node.keys
        try:
            req = decode_plan_request(payload)
        except ProtocolError as e:
            log.warning("malformed plan request: %s", e)
            self.node.reply_err(query, encode_error(MALFORMED, str(e)))
            return
        model = req["model"]
        self._newer(model.version)
        cancel = threading.Event()
        with self.lock:
            if model.version < self.latest:
                cancel.set()
            self.jobs.setdefault(model.version, []).append(cancel)
        try:
            if cancel.is_set():
                msg = PlanMsg(Status.CANCELLED, message=f"model is at v{self.latest}", model_version=model.version,
                              planner=self.name)
            else:
                start, goal = pose_mission(self.grammar, model, req["mission"])
                msg = make_plan(self.grammar, model, goal, req["mode"], req["time_limit"], cancel, self.name, start)
        except (GrammarError, MissionError) as e:
            msg = PlanMsg(Status.ERROR, message=str(e), model_version=model.version, planner=self.name)
        finally:
            with self.lock:
                evs = self.jobs.get(model.version, [])
                if cancel in evs:
                    evs.remove(cancel)
                if not evs:
                    self.jobs.pop(model.version, None)
        log.info("plan for v%d: %s, %d steps, %.1f ms", model.version, msg.status, len(msg.steps),
                 msg.seconds * 1000)
        self.node.reply(query, k.planner_plan, encode_plan(msg))

    def _verify(self, query, payload: bytes) -> None:
        try:
            req = decode_verify_request(payload)
        except ProtocolError as e:
            log.warning("malformed verify request: %s", e)
            self.node.reply_err(query, encode_error(MALFORMED, str(e)))
            return
        with self.verify_lock:
            valid, reason, steps = verify_proposal(self.verifier, req["current"], req["proposed"], req["time_limit"])
        log.info("verify v%d -> proposal: %s%s", req["current"].version, "valid" if valid else "invalid",
                 f" ({reason})" if reason and not valid else "")
        self.node.reply(query, self.node.keys.planner_verify, encode_verify_reply(valid, steps, reason))


def run(settings, comp, stop):
    grammar = load_grammar(comp["grammar"])
    with Node(settings.robot, spec_for(settings, comp), "planner", comp["name"]) as node:
        PlannerService(node, grammar, comp["name"])
        log.info("planner %s serving %s (%d rules)", comp["name"], node.keys.planner_plan, len(grammar.rules))
        stop.wait()


if __name__ == "__main__":
    sys.exit(service_main("planner", run))
