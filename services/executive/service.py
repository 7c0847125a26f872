"""The executive: wire <-> agm_services.executive.core.ExecutiveCore.

Threads: zenoh callbacks only enqueue (proposals, attribute updates, mission
changes) or answer from the latest published bytes (model, plan, mission get);
a proposal built on a version neither current, tentative nor recent is
answered stale at once, from the callback, without decoding its model.

One verify worker decodes the others in arrival order and verifies each
(asking the planner service, or in-process when none answers in time) against
the tentative head (``core.Head``): the model the proposals it verified valid
so far will make once committed, so it never waits for a commit.  One built
on an older version is moved onto the head when its change overlaps nothing
changed since.

One command worker mutates the core: it stages the verdicts in the order
verified (each accepted change journaled without an fsync), applies attribute
updates and missions, and when no more proposals are on their way (or after
``proposals_batch`` of them, or ``proposals_delay`` seconds) reaches a durable
point: one fsync for the whole batch, then the batch's attribute updates
republished, the model published once, a reply to each of its proposals, and
one replan.  Nothing is acknowledged before the
fsync that made it durable; if that fails, every proposal of the batch is
answered ``unavailable`` and the verify worker's head starts again from the
durable model.  A slow verification never holds up attribute updates.

One plan worker asks the planner service (or plans in-process) and publishes
plans; while proposals are still being verified or committed it waits for them
(at most ``replan_delay``), so that it plans once for the model they make.
"""

import collections
import dataclasses
import logging
import queue
import threading
import time
from pathlib import Path

from agm.aggl import load_grammar
from agm.model import WorldModel
from agm.problem import align_types
from agm.runtime.journal import Journal, JournalError
from agm.runtime.node import Node, query_payload
from agm.runtime.planning import make_plan
from agm.runtime.protocol import (
    ACCEPTED,
    MALFORMED,
    Event,
    PlanMsg,
    ProposalReply,
    ProtocolError,
    decode_agent_info,
    decode_attributes,
    decode_mission,
    decode_plan,
    decode_proposal,
    decode_verify_reply,
    encode_attributes,
    encode_error,
    encode_event,
    encode_mission,
    encode_mission_reply,
    encode_model,
    encode_plan,
    encode_plan_request,
    encode_proposal_reply,
    encode_verify_request,
    peek_int,
)
from agm.runtime.service import spec_for
from agm.state import State
from agm.verify import Verifier
from agm.worldio import load_world
from agm_services.executive.core import ExecutiveCore, Head, Verdict, Verified, stale_reply, verify_here

LOCAL_VERIFY = 0.05  # s: default of ``local_verify``, what verification the executive does itself

log = logging.getLogger("agm.executive")


class ExecutiveService:
    def __init__(self, node: Node, comp: dict, state_dir: Path):
        self.node, self.name, k = node, comp["name"], node.keys
        self.planner_timeout = float(comp.get("planner_timeout", 5.0))
        self.local_verify = float(comp.get("local_verify", LOCAL_VERIFY))  # 0: the planner service verifies all
        self.mode = comp.get("mode_planning", "optimal")
        grammar = load_grammar(comp["grammar"])
        world = load_world(comp["world"])
        for w in align_types(grammar, world, None, comp["world"]):
            log.warning("%s", w)
        self.verifier = Verifier(grammar)
        self.core = ExecutiveCore(grammar, world, Path(comp["mission"]).read_text(encoding="utf-8"),
                                  Journal(state_dir, int(comp.get("snapshot_every", 200)),
                                          int(comp.get("keep_segments", 8))), self._verify,
                                  int(comp.get("checkpoint_every", 5000)), int(comp.get("recent_versions", 64)))
        # Proposals and attribute updates are committed in batches: one fsync, then the
        # batch's proposals are answered, its updates republished (durable before anyone sees
        # them), the model published once and one replan asked for.  A batch with proposals
        # ends after proposals_batch of them, proposals_delay seconds after its first, or as
        # soon as no command is waiting and no more proposals are on their way (the verify
        # worker holds some, or agents not in the batch have lately been proposing at a rate
        # that brings one within proposals_delay: one agent alone, or agents taking turns,
        # never wait).  One of attribute updates alone ends after attributes_batch updates, or
        # when no command is waiting attributes_delay seconds after its first.
        self.proposals_batch = int(comp.get("proposals_batch", 64))
        self.proposals_delay = float(comp.get("proposals_delay", 0.005))
        self.attributes_batch = int(comp.get("attributes_batch", 256))
        self.attributes_delay = float(comp.get("attributes_delay", 0.005))
        self.replan_delay = float(comp.get("replan_delay", 0.1))   # see plan_loop
        self.verifying = False             # the verify worker holds a proposal (not yet a command)
        self.arrivals: collections.deque = collections.deque(maxlen=64)   # (monotonic, agent) it took
        self.batch: list[tuple] = []       # (query, Verified) of the proposals staged, in order
        self.pending_since = 0.0           # when the first update or proposal of the batch came
        self.head = Head(self.core)
        self.commands: queue.Queue = queue.Queue()
        self.proposals: queue.Queue = queue.Queue()   # (query, payload) for the verify worker
        self.replan = threading.Event()
        self.cancel = threading.Event()
        self.plan: PlanMsg | None = None
        self.model_bytes = encode_model(self.core.model)
        self.plan_bytes = None
        node.queryable(k.model, lambda q: node.reply(q, k.model, self.model_bytes))
        node.queryable(k.plan, self._get_plan)
        self.version = self.core.version     # as last acknowledged: what a stale check compares with
        node.queryable(k.proposal_all, self._on_proposal)
        node.queryable(k.mission, self._mission_query)
        node.subscribe(k.attributes_all, lambda s: self.commands.put(
            ("attributes", None, (str(s.key_expr), s.payload.to_bytes()))))
        self.live_agents: set[str] = set()
        self.agent_rules: dict[str, set[str]] = {}
        self.agents_lock = threading.Lock()
        node.watch_alive(self._on_agent_token, k.alive_role("agent"))

    # -- helpers ------------------------------------------------------------------
    def event(self, name: str, **detail) -> None:
        self.event_at(self.core.version, name, detail)

    def event_at(self, version: int, name: str, detail: dict) -> None:
        log.info("event %s v%d %s", name, version, detail or "")
        self.node.put(self.node.keys.events, encode_event(Event(self.name, name, version, detail)))

    def _verify(self, current: WorldModel, proposed: WorldModel, known: State | None = None) -> Verdict:
        # A small change is verified here within ``local_verify`` seconds: the planner service's
        # round trip cost more than the verification itself, and every agent waited behind it.
        # What that budget does not settle goes to the planner service, with the full limit.
        if self.local_verify > 0:
            local = verify_here(self.verifier, current, proposed, known, time_limit=self.local_verify)
            if not local.timed_out:
                return local
        a = self.node.get_one(self.node.keys.planner_verify, encode_verify_request(current, proposed),
                              timeout=self.planner_timeout)
        if a is not None and a.ok:
            try:
                r = decode_verify_reply(a.payload)
                return Verdict(r["valid"], r["reason"], "planner service",
                               tuple(str(st.get("rule")) for st in r["steps"] if isinstance(st, dict)),
                               r["timed_out"])
            except ProtocolError as e:
                log.warning("planner service sent a bad verify reply (%s); verifying in-process", e)
        return verify_here(self.verifier, current, proposed, known)

    def _on_agent_token(self, key: str, alive: bool) -> None:
        role_name = self.node.keys.parse_alive(key)
        if role_name is None:
            return
        name = role_name[1]
        log.info("agent %s %s", name, "is up" if alive else "is gone")
        with self.agents_lock:
            if alive:
                self.live_agents.add(name)
            else:
                self.live_agents.discard(name)
            self.agent_rules.pop(name, None)
        self.commands.put(("agents", None, b""))

    def _get_plan(self, query):
        if self.plan_bytes is not None:
            self.node.reply(query, self.node.keys.plan, self.plan_bytes)

    def _mission_query(self, query):
        payload = query_payload(query)
        if payload:
            self.commands.put(("mission", query, payload))
        else:
            self.node.reply(query, self.node.keys.mission,
                            encode_mission(self.core.mission_text, version=self.core.version))

    def publish_model(self) -> None:
        self.model_bytes = encode_model(self.core.model)
        self.node.put(self.node.keys.model, self.model_bytes)

    # -- proposals ----------------------------------------------------------------------
    def _on_proposal(self, query) -> None:
        payload = query_payload(query)
        if not self._answer_if_stale(query, payload):
            self.proposals.put((query, payload))

    def _answer_if_stale(self, query, payload: bytes) -> bool:
        """Answer a proposal whose base is not the current version: stale whatever it
        holds, so neither its model is decoded nor does it wait behind verifications.
        False when it is not (or cannot tell: the worker answers it in full)."""
        base, version = peek_int(payload, "base_version"), self.version
        if base is None or self.head.known(base):     # the head, tentative or recent: the worker may move it
            return False
        key = str(query.key_expr)
        try:
            agent = self.node.keys.sender(key, "proposal")
        except ProtocolError:
            return False
        reply = stale_reply(base, version)
        self.node.reply(query, key, encode_proposal_reply(reply))
        query.drop()
        self.commands.put(("event", None, ("proposal_rejected", {"agent": agent, "code": reply.code,
                                                                 "reason": reply.reason})))
        return True

    # -- verify worker ----------------------------------------------------------------
    def verify_loop(self, stop: threading.Event) -> None:
        """Decode and verify proposals in arrival order, against the tentative head;
        the command worker commits the verdicts in the same order."""
        while not stop.is_set():
            try:
                query, payload = self.proposals.get(timeout=0.5)
            except queue.Empty:
                continue
            self.verifying = True
            try:
                self.verify_one(query, payload)
            except Exception:
                log.exception("verifying a proposal failed")
                query.drop()
            finally:
                self.verifying = False

    def verify_one(self, query, payload: bytes) -> None:
        if self._answer_if_stale(query, payload):      # the version moved on while it waited
            return
        key = str(query.key_expr)
        try:
            agent = self.node.keys.sender(key, "proposal")   # who proposes: the key says, not the payload
        except ProtocolError as e:      # a wildcard query names no agent, and has no key to reply on
            self.node.reply_err(query, encode_error(MALFORMED, str(e)))
            query.drop()
            return
        try:
            p = decode_proposal(payload, agent=agent)
        except ProtocolError as e:
            self.node.reply(query, key, encode_proposal_reply(ProposalReply(False, self.version, str(e),
                                                                            MALFORMED)))
            query.drop()
            self.commands.put(("event", None, ("proposal_rejected", {"agent": agent, "code": MALFORMED,
                                                                     "reason": str(e)})))
            return
        self.arrivals.append((time.monotonic(), agent))
        # on the head (moved there from an older base); committed in this order
        self.commands.put(("proposal", query, self.head.verify(p, self._verify)))

    # -- command worker ---------------------------------------------------------------
    def command_loop(self, stop: threading.Event) -> None:
        while not stop.is_set():
            timeout = 0.5
            if self.batch:         # commit what is staged, unless more proposals are on their way
                timeout = max(0.0, self.pending_since + self.proposals_delay - time.monotonic()) \
                    if self._more_coming() else 0.0
            elif self.core.unsynced_updates:
                timeout = max(0.0, self.pending_since + self.attributes_delay - time.monotonic())
            try:
                kind, query, payload = self.commands.get(timeout=timeout) if timeout > 0 else \
                    self.commands.get_nowait()
            except queue.Empty:
                self.flush()
                continue
            try:
                getattr(self, f"do_{kind}")(query, payload)
            except Exception:
                log.exception("handling %s failed", kind)
            finally:
                if query is not None and kind != "proposal":   # a proposal is answered at its durable point
                    query.drop()
            if self._flush_due():
                self.flush()
        self.flush()

    def _verifying(self) -> bool:
        """Whether the verify worker holds or has queued proposals (their commands will follow)."""
        return self.verifying or not self.proposals.empty()

    def _more_coming(self) -> bool:
        """Whether more proposals are likely to join the batch within proposals_delay: the
        verify worker holds some, or agents not in the batch (one in it waits for its
        answer) proposed lately at a rate that brings one within the delay."""
        if self._verifying():
            return True
        now, window = time.monotonic(), 5 * self.proposals_delay
        mine = {v.proposal.agent for _, v in self.batch}
        others = sum(1 for t, a in list(self.arrivals) if now - t < window and a not in mine)
        return others / window * self.proposals_delay >= 0.5     # proposals expected within the delay

    def _flush_due(self) -> bool:
        n, updates = len(self.batch), self.core.unsynced_updates
        if not n and not updates:
            return False
        if n >= self.proposals_batch or updates >= self.attributes_batch:
            return True
        now = time.monotonic()
        if n:     # a proposal waits for no more than a short burst of commands and verdicts
            return now >= self.pending_since + self.proposals_delay or \
                self.commands.empty() and not self._more_coming()
        return now >= self.pending_since + self.attributes_delay and self.commands.empty()

    def _pending(self) -> None:
        if not self.batch and not self.core.unsynced_updates:
            self.pending_since = time.monotonic()

    def flush(self) -> None:
        """The durable point: one fsync for the proposals and attribute updates staged
        since the last, then the answers, the updates republished, the model published
        once, the events, and one replan."""
        if not self.batch and not self.core.unsynced_updates and not self.core.staged:
            return
        batch, self.batch = self.batch, []
        s = self.core.sync()
        self.version = self.core.version
        if len(s.decisions) != len(batch):       # cannot be: one decision per proposal staged
            log.error("%d decisions for %d proposals staged", len(s.decisions), len(batch))
        accepted = any(d.reply.code == ACCEPTED for d in s.decisions)
        for u in s.updates:
            self.node.put(self.node.keys.model_attributes, encode_attributes(u))
        if accepted:          # before the replies: an agent that asks for the model gets the one its reply names
            self.publish_model()
        elif s.updates:
            self.model_bytes = encode_model(self.core.model)
        for (query, v), d in zip(batch, s.decisions):
            self.node.reply(query, str(query.key_expr), encode_proposal_reply(d.reply))
            query.drop()
            if d.reply.code != ACCEPTED and v.verdict is not None and v.verdict.valid:
                self.head.broken(v.epoch)        # the head it made never came to be
        if s.dropped:
            why = "a write failed" if s.error is None else s.error.strerror or str(s.error)
            log.error("attribute updates not durable (%s): %d dropped", why, s.dropped)
            self.event("attributes_rejected", reason=f"cannot be made durable ({why}); {s.dropped} updates dropped")
        for (_, v), d in zip(batch, s.decisions):
            if d.reply.code == ACCEPTED:
                self.event_at(d.reply.version, "proposal_accepted",
                              {"agent": d.agent, "rules": list(d.rules), "verify_seconds": round(d.seconds, 4),
                               "base_version": v.proposal.base_version})
            else:
                self.event_at(d.reply.version, "proposal_rejected",
                              {"agent": d.agent, "code": d.reply.code, "reason": d.reply.reason})
        if accepted:
            self.cancel.set()
            self.replan.set()

    def do_proposal(self, query, v: Verified) -> None:
        self._pending()
        try:
            self.core.stage(v.proposal, v.verdict, v.seconds, v.on)
        except Exception:
            query.drop()       # not staged: nobody answers it
            raise
        self.batch.append((query, v))     # answered at the batch's durable point

    def do_attributes(self, _query, sample) -> None:
        key, payload = sample
        self._pending()
        try:
            agent = self.node.keys.sender(key, "attributes")     # the key says who sent it
            self.core.update_attributes(decode_attributes(payload, agent=agent))
        except ProtocolError as e:
            log.warning("attribute update rejected: %s", e)
            self.event("attributes_rejected", reason=str(e))
        except OSError as e:      # a full disk: the update is not applied (nor what the batch staged before it)
            log.error("attribute update not durable (%s)", e.strerror or e)
            self.event("attributes_rejected", reason=f"cannot be made durable ({e.strerror or e})")

    def do_event(self, _query, event) -> None:
        name, detail = event
        self.event(name, **detail)

    def do_mission(self, query, payload) -> None:
        self.flush()                 # what came before it first
        try:
            text = decode_mission(payload)
        except ProtocolError as e:
            ok, reason, text = False, str(e), ""
        else:
            ok, reason = self.core.set_mission(text)
        self.node.reply(query, self.node.keys.mission, encode_mission_reply(ok, self.core.mission_text, reason,
                                                                            self.core.version))
        if ok:
            self.event("mission_changed", text=text)
            self.cancel.set()
            self.replan.set()
        else:
            self.event("mission_rejected", reason=reason)

    def do_agents(self, _query, _payload) -> None:
        if self.plan is None:
            return
        missing = self.missing_agents(self.plan)
        if missing != self.plan.missing_agents:
            self.publish_plan(dataclasses.replace(self.plan, missing_agents=missing))

    # -- planning ---------------------------------------------------------------------
    def missing_agents(self, plan: PlanMsg) -> list[str]:
        """Rules of the plan that no live agent implements (liveliness tokens,
        and each agent's declaration, fetched once per appearance)."""
        k = self.node.keys
        rules = set()
        with self.agents_lock:
            live, known = sorted(self.live_agents), dict(self.agent_rules)
        for name in live:
            if name not in known:
                a = self.node.get_one(k.agent_info(name), timeout=1.0)
                try:
                    if a is None or not a.ok:
                        raise ProtocolError(k.agent_info(name), "no declaration answered")
                    known[name] = set(decode_agent_info(a.payload)["rules"])
                except ProtocolError as e:
                    log.warning("agent %s: %s", name, e)
                    continue
                with self.agents_lock:
                    if name in self.live_agents:
                        self.agent_rules[name] = known[name]
            rules |= known[name]
        return sorted({s.rule for s in plan.steps} - rules)

    def publish_plan(self, plan: PlanMsg) -> None:
        self.plan, self.plan_bytes = plan, encode_plan(plan)
        self.node.put(self.node.keys.plan, self.plan_bytes)

    def plan_loop(self, stop: threading.Event) -> None:
        while not stop.is_set():
            if not self.replan.wait(timeout=0.5):
                continue
            # Proposals still being verified or committed would make this model old before its
            # plan is out, and the plan would be thrown away: plan once they are in (waiting at
            # most replan_delay seconds: a verification that takes long does not hold it up).
            due = time.monotonic() + self.replan_delay
            while (self.batch or self._verifying()) and time.monotonic() < due and not stop.is_set():
                time.sleep(0.002)
            self.replan.clear()
            self.cancel.clear()
            model, mission, text = self.core.snapshot()
            plan = self._ask_planner(model, text)
            if plan is not None and plan.status == "cancelled" and not self.replan.is_set():
                plan = None  # cancelled for a version we never published: plan here instead
            if plan is None:
                plan = make_plan(self.core.grammar, model, mission, self.mode, None, self.cancel)
            if plan.status == "cancelled" or model.version != self.core.version or self.replan.is_set():
                continue  # a newer model or mission is waiting
            plan.missing_agents = self.missing_agents(plan)
            self.publish_plan(plan)
            self.event("plan", status=plan.status, steps=len(plan.steps), cost=plan.cost, planner=plan.planner,
                       seconds=plan.seconds, rules=[s.rule for s in plan.steps],
                       missing_agents=plan.missing_agents)
            if plan.missing_agents:
                self.event("agents_missing", rules=plan.missing_agents)
            if plan.mission_achieved:
                self.event("mission_achieved")

    def _ask_planner(self, model, text) -> PlanMsg | None:
        a = self.node.get_one(self.node.keys.planner_plan, encode_plan_request(model, text, self.mode),
                              timeout=self.planner_timeout)
        if a is not None and a.ok:
            try:
                p = decode_plan(a.payload)
                if p.model_version == model.version and p.status != "error":
                    return p
                if p.status == "error":
                    log.warning("planner service: %s", p.message)
            except ProtocolError as e:
                log.warning("planner service sent a bad plan (%s)", e)
        why = "no planner service answered" if a is None else "the planner service's answer was unusable"
        self.event("planner_fallback", reason=f"{why} within {self.planner_timeout:g} s; planning in-process")
        return None


def run(settings, comp, stop):
    with Node(settings.robot, spec_for(settings, comp), "executive", comp["name"]) as node:
        try:
            svc = ExecutiveService(node, comp, settings.state_dir / comp["name"])
        except JournalError as e:       # damaged or locked state: say why, and start nothing
            log.error("cannot resume: %s", e)
            return 2
        threads = [threading.Thread(target=f, args=(stop,), daemon=True, name=f.__name__)
                   for f in (svc.command_loop, svc.plan_loop, svc.verify_loop)]
        for t in threads:
            t.start()
        svc.publish_model()
        svc.event("resumed" if svc.core.resumed else "started", version=svc.core.version)
        svc.replan.set()
        stop.wait()
        threads[0].join(timeout=5)  # the command loop: finishes the change it is journaling
        threads[1].join(timeout=1)  # the plan loop: at most a plan left unpublished
        threads[2].join(timeout=1)  # the verify loop: an unanswered proposal is the agent's to resend
        svc.core.journal.close()

