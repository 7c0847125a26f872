"""The planner service: queryables ``planner/plan`` and ``planner/verify`` over
core.PlannerCore (each request on its own thread, so a long search does not
hold up verification); model broadcasts tell the core which versions are
current.
"""

import logging
import threading

from agm.aggl import load_grammar
from agm.runtime.node import Node, query_payload
from agm.runtime.protocol import (
    MALFORMED,
    ProtocolError,
    decode_model,
    decode_plan_request,
    decode_verify_request,
    encode_error,
    encode_plan,
    encode_verify_reply,
    peek_int,
)
from agm.runtime.service import spec_for
from agm_services.planner.core import PlannerCore

log = logging.getLogger("agm.planner")


class PlannerService:
    def __init__(self, node: Node, core: PlannerCore):
        self.node, self.core = node, core
        k = node.keys
        node.queryable(k.planner_plan, lambda q: self._spawn(self._plan, q))
        node.queryable(k.planner_verify, lambda q: self._spawn(self._verify, q))
        node.subscribe(k.model, self._on_model)

    def _spawn(self, fn, query):
        payload = query_payload(query)
        threading.Thread(target=fn, args=(query, payload), daemon=True).start()

    def _on_model(self, sample) -> None:
        # only the version matters here (what a plan request is cancelled by): read it without
        # decoding the model; a bad payload raises ProtocolError, which the node logs and drops
        payload = sample.payload.to_bytes()
        version = peek_int(payload, "version")
        self.core.model_seen(version if version is not None else decode_model(payload).version)

    def _plan(self, query, payload: bytes) -> None:
        try:
            req = decode_plan_request(payload)
        except ProtocolError as e:
            log.warning("malformed plan request: %s", e)
            self.node.reply_err(query, encode_error(MALFORMED, str(e)))
            return
        msg = self.core.plan(req["model"], req["mission"], req["mode"], req["time_limit"])
        log.info("plan for v%d: %s, %d steps, %.1f ms", msg.model_version, msg.status, len(msg.steps),
                 msg.seconds * 1000)
        self.node.reply(query, self.node.keys.planner_plan, encode_plan(msg))

    def _verify(self, query, payload: bytes) -> None:
        try:
            req = decode_verify_request(payload)
        except ProtocolError as e:
            log.warning("malformed verify request: %s", e)
            self.node.reply_err(query, encode_error(MALFORMED, str(e)))
            return
        r = self.core.verify(req["current"], req["proposed"], req["time_limit"])
        verdict = "valid" if r.valid else "timed out" if r.timed_out else "invalid"
        log.info("verify v%d -> proposal: %s in %.1f ms%s", req["current"].version, verdict, r.seconds * 1000,
                 f" ({r.reason})" if r.reason and not r.valid else "")
        self.node.reply(query, self.node.keys.planner_verify,
                        encode_verify_reply(r.valid, [s.to_dict() for s in r.steps], r.reason, r.seconds,
                                            r.timed_out))


def run(settings, comp, stop):
    grammar = load_grammar(comp["grammar"])
    with Node(settings.robot, spec_for(settings, comp), "planner", comp["name"]) as node:
        PlannerService(node, PlannerCore(grammar, comp["name"]))
        log.info("planner %s serving %s (%d rules)", comp["name"], node.keys.planner_plan, len(grammar.rules))
        stop.wait()
