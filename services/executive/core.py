"""The executive's state machine, without transport: the current model and
mission, what a proposal, an attribute update or a mission change does to
them, and the journal that makes each change durable before it is
acknowledged.  services/executive/service.py wires it to Zenoh.

Typed in, typed out: ``propose(Proposal) -> Decision``, with verification
passed in as a function returning a ``Verdict`` (its rules included), so the
core is tested without Zenoh (tests/test_executive_core.py).  ``commit``
takes a verdict reached earlier, so the service can verify (a network query
to the planner service) off the thread that mutates the core.

Group commit: ``stage`` decides on a verdict and journals an accepted change
without an fsync, and ``update_attributes`` journals an update the same way;
``sync()`` is the durable point, one fsync for everything staged since the
last, and only then are the staged decisions final (``Synced``: the answers to
send, the updates to republish).  If a write or that fsync fails (a full
disk), the journal and the core go back to the last durable state and every
proposal staged since is answered ``unavailable``.  ``commit`` is ``stage``
then ``sync``.

``Head`` is the verify worker's side: the model the proposals verified valid
so far will make once committed (the tentative head), so that the next is
verified against it while they wait for their commit and its fsync.

All mutations of the core are meant to be called from one thread (the
service's command worker); readers take ``snapshot()``, a consistent (model,
mission) pair.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Protocol

from agm.aggl import GrammarError
from agm.grammar import Grammar, Mission
from agm.mission import MissionError
from agm.model import WorldModel, rebase
from agm.runtime.journal import Journal, model_change
from agm.runtime.planning import load_mission_text, verify_proposal
from agm.runtime.protocol import (
    ACCEPTED,
    INVALID,
    STALE,
    TIMEOUT,
    UNAVAILABLE,
    AttributeUpdate,
    Proposal,
    ProposalReply,
    ProtocolError,
)
from agm.state import State
from agm.verify import Verifier

log = logging.getLogger("agm.executive")


@dataclass(frozen=True)
class Verdict:
    """What verifying a proposed model against the current one found."""
    valid: bool
    reason: str
    via: str                       # who verified: "planner service", "in-process verifier"
    rules: tuple[str, ...] = ()    # the rules of the step sequence that explains the change
    timed_out: bool = False        # the time limit ended verification: not proven either way
    # When valid and verified here: the proposed model's structure as the verifier holds it,
    # passed back as ``known`` when that model is the current one (``Head``).
    state: State | None = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class Verified:
    """A proposal on its way from the verify worker to the command worker."""
    proposal: Proposal             # as its agent sent it (built on its base_version)
    on: int                        # the version the verdict was reached on (the head's)
    verdict: Verdict | None        # None: not verified (stale)
    seconds: float = 0.0           # time spent verifying
    epoch: int = 0                 # the head's epoch (``Head.broken``)


class Verification(Protocol):
    """verify(current, proposed) -> Verdict; ``known``, when given, is ``current``'s
    structure as an earlier valid verdict's ``state`` held it (``current`` unchanged since)."""

    def __call__(self, current: WorldModel, proposed: WorldModel, known: State | None = None) -> Verdict: ...


def verify_here(verifier: Verifier, current: WorldModel, proposed: WorldModel, known: State | None = None,
                time_limit: float = 1.0) -> Verdict:
    """Verify in this process (the grammar's own verifier), as a Verdict."""
    r = verify_proposal(verifier, current if known is None else known, proposed, time_limit=time_limit)
    return Verdict(r.valid, r.reason, "in-process verifier", tuple(s.rule for s in r.steps), r.timed_out, r.state)


@dataclass(frozen=True)
class Decision:
    """The executive's answer to one proposal."""
    reply: ProposalReply
    agent: str
    rules: tuple[str, ...] = ()    # on acceptance: the rules the change was verified as
    seconds: float = 0.0           # time spent verifying


def stale_reply(base_version: int, version: int) -> ProposalReply:
    """The reply to a proposal built on another version than the current one."""
    return ProposalReply(False, version, f"stale: proposal is based on v{base_version}, the model is at v{version}",
                         STALE)


def unavailable_reply(version: int, e: OSError) -> ProposalReply:
    """The reply to a proposal whose change (or batch) could not be made durable."""
    return ProposalReply(False, version, f"not accepted: the change cannot be made durable ({e.strerror or e}); "
                                         f"nothing changed, retry later", UNAVAILABLE)


@dataclass(frozen=True)
class Synced:
    """What a durable point (``ExecutiveCore.sync``) settled: every proposal staged
    since the last one, answered, in the order staged, and the attribute updates now
    durable, to republish (in the order applied)."""
    decisions: tuple[Decision, ...] = ()
    updates: tuple[AttributeUpdate, ...] = ()
    dropped: int = 0               # attribute updates applied since the last sync but lost (not durable)
    error: OSError | None = None   # the last write or fsync that failed since the last sync


def _moved(p: Proposal, base: WorldModel | None, head: WorldModel, head_version: int) -> WorldModel | None:
    """``p``'s model as the same change made on ``head`` (at ``head_version``), given the
    model ``base`` at ``p.base_version``; None when the base is not known, is ahead of
    the head, or its change overlaps one made since (``agm.model.rebase``)."""
    if p.base_version == head_version:
        return p.model
    if base is None or p.base_version > head_version:
        return None
    return rebase(p.model, base, head)


class ExecutiveCore:
    def __init__(self, grammar: Grammar, world: WorldModel, mission_text: str, journal: Journal,
                 verify: Verification, checkpoint_every: int = 5000, recent_versions: int = 64):
        self.grammar = grammar
        self.checkpoint_every = max(1, checkpoint_every)
        self.journal = journal
        self.verify = verify
        rec = journal.recover()
        self.resumed = rec is not None
        if rec is not None:
            self.model = WorldModel.from_dict(rec["model"], where=f"{journal.dir} record {rec['seq']}")
            self.mission_text = rec["mission"]
            log.info("resumed from %s at model v%d (record %d)", journal.dir, self.model.version, rec["seq"])
        else:
            self.model = world.copy()
            self.mission_text = mission_text
            self._write("init")
            log.info("fresh start in %s at model v%d", journal.dir, self.model.version)
        self.mission: Mission = load_mission_text(grammar, self.model, self.mission_text)
        # The model as of each of the last few structural changes, by version: the bases
        # proposals are built on.  A proposal is merged with the current model (rebase), so
        # that attribute updates since its base survive it, and one built on an older
        # version whose change overlaps nothing changed since is moved onto the current one.
        # Versions staged since the last durable point are here too; none is dropped before
        # the next durable point, so the last durable version is always here.
        # Models are never changed in place once current (each change makes a new one), so
        # they are shared here, and with readers (``snapshot``, the verify worker), uncopied.
        self.recent: dict[int, WorldModel] = {self.version: self.model}
        self.recent_versions = max(1, recent_versions)
        self._decisions: list[Decision] = []          # staged since the last sync()
        self._updates: list[AttributeUpdate] = []     # applied since the last sync()
        self._dropped = 0
        self._error: OSError | None = None

    @property
    def version(self) -> int:
        return self.model.version

    @property
    def structural(self) -> WorldModel:
        """The model as of its last structural change (attributes as they were then)."""
        return self.recent[self.version]

    @property
    def staged(self) -> int:
        """Proposals staged since the last durable point."""
        return len(self._decisions)

    @property
    def unsynced_updates(self) -> int:
        """Attribute updates applied since the last durable point."""
        return len(self._updates)

    def moved(self, p: Proposal) -> WorldModel | None:
        """``p``'s change made on the current model (``p.model`` itself when built on it);
        None when its base is too old to be known, ahead, or its change overlaps one
        made since (``agm.model.rebase``)."""
        return _moved(p, self.recent.get(p.base_version), self.model, self.version)

    def snapshot(self) -> tuple[WorldModel, Mission, str]:
        return self.model, self.mission, self.mission_text

    def _state(self) -> dict:
        """The whole state, as the first record and every snapshot hold it."""
        return {"model": self.model.to_dict(), "mission": self.mission_text}

    def _write(self, kind: str, body: dict | None = None, **detail) -> None:
        """Journal a change durably: ``body`` is what it changed (the whole state when None)."""
        self.journal.append(kind, self._state() if body is None else body, full=self._state, **detail)

    # -- proposals --------------------------------------------------------------
    def propose(self, p: Proposal) -> Decision:
        """Verify and decide on a proposal (moved onto the current version when it
        was built on an older one); on acceptance the new model is journaled
        before this returns."""
        proposed = self.moved(p)
        if proposed is None:
            return self.commit(p, None)
        t0 = time.perf_counter()
        verdict = self.verify(self.model, proposed)
        return self.commit(p, verdict, time.perf_counter() - t0, self.version)

    def commit(self, p: Proposal, verdict: Verdict | None, seconds: float = 0.0, on: int | None = None) -> Decision:
        """``stage`` then ``sync``: the decision on ``p``, an accepted change journaled
        and durable before this returns (with whatever was staged before it)."""
        self.stage(p, verdict, seconds, on)
        return self.sync().decisions[-1]

    def stage(self, p: Proposal, verdict: Verdict | None, seconds: float = 0.0, on: int | None = None) -> Decision:
        """Decide on ``p`` (as its agent sent it, built on ``p.base_version``) with a
        verdict reached earlier on the model at version ``on`` (default: its base; a
        later one when the verify worker moved its change there; verdict None: not
        verified).  A verdict reached on another version than the current one is
        stale whatever it says; so is one that does not hold on a later version than
        the agent's (on its own base it may be fine: the agent looks again).  An
        accepted change is applied and journaled without an fsync: the decision is
        provisional until ``sync()``, which returns it final (every decision staged is
        answered from there, in order).  A failed write loses the batch staged so far
        as a whole: each of its proposals is answered ``unavailable``."""
        d = self._decide(p, verdict, seconds, p.base_version if on is None else on)
        self._decisions.append(d)
        return d

    def _decide(self, p: Proposal, verdict: Verdict | None, seconds: float, on: int) -> Decision:
        built_on = p.base_version
        if on > self.version and verdict is not None:     # the head it was verified on never came to be
            return Decision(ProposalReply(False, self.version, f"stale: verified after a change that was not "
                                                               f"accepted after all; the model is at v{self.version}",
                                          STALE), p.agent, seconds=seconds)
        if on != self.version or verdict is None:
            return Decision(stale_reply(built_on, self.version), p.agent, seconds=seconds)
        if verdict.timed_out:
            return Decision(ProposalReply(False, self.version, f"not verified ({verdict.via}): {verdict.reason}",
                                          TIMEOUT), p.agent, seconds=seconds)
        if not verdict.valid:
            if built_on != on:
                return Decision(ProposalReply(False, self.version, f"stale: proposal is based on v{built_on}; "
                                                                   f"its change does not hold on v{self.version}: "
                                                                   f"{verdict.reason}", STALE), p.agent,
                                seconds=seconds)
            return Decision(ProposalReply(False, self.version, f"rejected by the grammar ({verdict.via}): "
                                                               f"{verdict.reason}", INVALID), p.agent,
                            seconds=seconds)
        # its change made on the current model: merged attribute by attribute with its own
        # base, so that updates since survive it (the structure is what was verified)
        base = self.recent.get(built_on)
        new = None if base is None else rebase(p.model, base, self.model)
        if new is None:     # its base left the versions kept while it waited
            return Decision(stale_reply(built_on, self.version), p.agent, seconds=seconds)
        new.version = self.version + 1
        old, self.model = self.model, new
        try:
            self.journal.write("proposal", {"change": model_change(old, new)}, agent=p.agent, base_version=built_on,
                               rules=list(verdict.rules))     # (what explained it: for the record)
        except OSError as e:
            self._lost(e)
            return Decision(unavailable_reply(self.version, e), p.agent, seconds=seconds)
        self.recent[new.version] = new     # the current model is replaced, never changed in place
        return Decision(ProposalReply(True, self.version, f"verified ({verdict.via})", ACCEPTED), p.agent,
                        verdict.rules, seconds)

    def sync(self) -> Synced:
        """The durable point: one fsync for every proposal and attribute update staged
        since the last (and a snapshot when one is due); then their decisions are
        final.  On OSError (a full disk) the journal and the core go back to the last
        durable state: every proposal staged since is answered ``unavailable`` and
        every update since is dropped, never to be republished."""
        try:     # and a snapshot after many deltas, so that recovery replays few
            self.journal.sync(full=self._state, checkpoint=self.journal.deltas_since_full >= self.checkpoint_every)
        except OSError as e:
            self._lost(e)
        else:
            for v in [v for v in self.recent if v <= self.version - self.recent_versions]:
                del self.recent[v]
        out = Synced(tuple(self._decisions), tuple(self._updates), self._dropped, self._error)
        self._decisions, self._updates, self._dropped, self._error = [], [], 0, None
        return out

    def _lost(self, e: OSError) -> None:
        """A write or fsync failed: everything since the last durable point is gone."""
        self.restore()
        self._decisions = [d if d.reply.code == UNAVAILABLE else
                           Decision(unavailable_reply(self.version, e), d.agent, seconds=d.seconds)
                           for d in self._decisions]
        self._dropped += len(self._updates)
        self._updates = []
        self._error = e

    # -- attribute updates ------------------------------------------------------
    def update_attributes(self, u: AttributeUpdate) -> AttributeUpdate:
        """Apply an attribute-only update (no verification, no replanning);
        raises ProtocolError naming the bad field.  The version is unchanged.
        The update is journaled as a delta that is durable only after ``sync()``,
        which returns it to republish.  On OSError (a full disk) it is not
        applied, everything since the last durable point is dropped as at a
        failed ``sync()``, and the error is raised."""
        if u.base_version is not None and u.base_version != self.version:
            raise ProtocolError("attributes.base_version",
                                f"stale: update is based on v{u.base_version}, the model is at v{self.version}")
        new = self.model.copy()
        u.apply_to(new)
        self.model = new
        try:
            d = u.to_dict()
            self.journal.append_delta("attributes", {"symbols": d["symbols"], "links": d["links"]}, agent=u.agent)
        except OSError as e:
            self._lost(e)
            raise
        u.version = self.version
        self._updates.append(u)
        return u

    def restore(self) -> None:
        """Back to the journal's last durable state (after a write failed)."""
        rec = self.journal.recover()
        if rec is not None:
            self.model = WorldModel.from_dict(rec["model"], where=f"{self.journal.dir} record {rec['seq']}")
            if rec["mission"] != self.mission_text:
                self.mission_text = rec["mission"]
                self.mission = load_mission_text(self.grammar, self.model, self.mission_text)
        for v in [v for v in self.recent if v > self.version]:
            del self.recent[v]        # staged, never durable
        log.warning("journal write failed: back to model v%d as journaled", self.version)

    # -- mission ------------------------------------------------------------------
    def set_mission(self, text: str) -> tuple[bool, str]:
        try:
            m = load_mission_text(self.grammar, self.model, text)
        except (GrammarError, MissionError) as e:
            return False, str(e)
        old = self.mission, self.mission_text
        self.mission, self.mission_text = m, text
        try:
            self._write("mission", {"mission": text})
        except OSError as e:
            self._lost(e)
            self.mission, self.mission_text = old
            return False, f"the mission cannot be made durable ({e.strerror or e}); the old one stays"
        return True, "mission set"


class Head:
    """The verify worker's model: what the proposals verified valid so far will make
    once committed (the tentative head, ``model`` at ``version``), so that the next
    proposal is verified against it without waiting for their commit and fsync.  A
    proposal built on an older version is moved onto the head (``prepare``), its base
    taken from the core's recent versions or from the head's own tentative ones.

    The head is only ever a guess: ``ExecutiveCore.stage`` accepts a verdict only when
    it was reached on the version then current, and the command worker commits in the
    order verified, so a verdict reached on a head that never came to be is stale.  When
    a proposal verified valid is not accepted after all (a failed write or fsync), the
    command worker calls ``broken`` with the ``epoch`` it was verified in, and the next
    ``prepare`` starts a new epoch on the core's model.  Everything else is called from
    the verify worker only; ``known`` is read from any thread."""

    def __init__(self, core: ExecutiveCore):
        self.core = core
        self.model, self.version = core.model, core.model.version
        # ``model``'s structure as the last valid verdict left it (None: not known).  Sound
        # because no model is changed in place once made: the core copies before it updates.
        self.state: State | None = None
        self.chain: dict[int, WorldModel] = {}   # tentative models by version (structure is what counts)
        self.epoch = 0
        self._broken = -1

    def known(self, base: int) -> bool:
        """Whether a proposal built on ``base`` may be verified (on the head, or moved
        onto it); False: it is stale whatever it holds."""
        return base == self.version or base in self.chain or base in self.core.recent

    def broken(self, epoch: int) -> None:
        """A proposal verified valid in ``epoch`` was not accepted: the head built on it is void."""
        self._broken = epoch

    def prepare(self, p: Proposal) -> WorldModel | None:
        """The model to verify for ``p`` against ``self.model``: its change made on the
        head; None when it is stale (its base unknown, ahead, or overlapping a change
        made since)."""
        if self._broken == self.epoch:
            self.epoch += 1
            self.chain.clear()
            m = self.core.model       # one read: the model and its version agree
            self.model, self.version, self.state = m, m.version, None
        base = self.chain.get(p.base_version)
        return _moved(p, self.core.recent.get(p.base_version) if base is None else base, self.model, self.version)

    def verify(self, p: Proposal, verification: Verification) -> Verified:
        """Verify ``p`` on the head (``prepare``); when valid, the head moves on."""
        proposed = self.prepare(p)
        on, epoch = self.version, self.epoch
        if proposed is None:
            return Verified(p, on, None, 0.0, epoch)
        t0 = time.perf_counter()
        verdict = verification(self.model, proposed, known=self.state)
        seconds = time.perf_counter() - t0
        if verdict.valid:
            self.advance(proposed, verdict.state)   # the next is verified against the model this one makes
        return Verified(p, on, verdict, seconds, epoch)

    def advance(self, proposed: WorldModel, state: State | None = None) -> None:
        """``proposed`` (from ``prepare``) was verified valid: it is the head now
        (``state``: its structure, from the verdict)."""
        self.version += 1
        self.model = self.chain[self.version] = proposed
        self.state = state
        self.chain.pop(self.version - self.core.recent_versions, None)
