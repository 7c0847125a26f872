"""The executive's core without Zenoh: proposals, attribute updates, missions and the journal,
with the real verifier and a real journal in a temporary directory."""

from pathlib import Path

import pytest

from agm.planner import plan
from agm.problem import load_problem
from agm.rewrite import Engine, apply_to_model
from agm.runtime.journal import Journal
from agm.runtime.protocol import ACCEPTED, INVALID, STALE, UNAVAILABLE, AttributeUpdate, Proposal, ProtocolError
from agm.state import State
from agm.verify import Verifier
from agm_services.executive.core import Decision, ExecutiveCore, Head, Verdict, verify_here

ROOT = Path(__file__).resolve().parent.parent
GRAMMAR, WORLD, MISSION = (ROOT / "grammars" / n for n in ("mug.aggl", "mug-world.xml", "mug-mission.aggt"))


class InProcess:
    """The executive's in-process verification, counting its calls."""

    def __init__(self, grammar):
        self.verifier, self.calls, self.known = Verifier(grammar), 0, []

    def __call__(self, current, proposed, known=None) -> Verdict:
        self.calls += 1
        self.known.append(known)
        return verify_here(self.verifier, current, proposed, known)


@pytest.fixture
def setup(tmp_path):
    p = load_problem(GRAMMAR, WORLD, MISSION)
    verify = InProcess(p.grammar)
    core = ExecutiveCore(p.grammar, p.world, MISSION.read_text(), Journal(tmp_path), verify)
    first = plan(p.grammar, p.world, p.mission).steps[0]
    proposed = apply_to_model(Engine(p.grammar), core.model, first)
    return p, core, verify, first, proposed, tmp_path


def test_an_accepted_proposal_is_journaled_before_the_decision_and_names_its_rules(setup):
    p, core, verify, first, proposed, tmp = setup
    d = core.propose(Proposal("yaw", core.version, proposed))
    assert isinstance(d, Decision) and d.reply.code == ACCEPTED and d.agent == "yaw"
    assert d.rules == (first.rule,) and d.seconds > 0 and verify.calls == 1
    assert core.version == 1 and core.model.same_structure(proposed)
    core.journal.close()                                                    # a restart ...
    again = ExecutiveCore(p.grammar, p.world, "", Journal(tmp), verify)     # ... resumes it
    assert again.resumed and again.version == 1 and again.model.same_structure(proposed)
    assert again.mission_text == MISSION.read_text()


def test_a_stale_proposal_is_not_verified_and_changes_nothing(setup):
    _, core, verify, _, proposed, _ = setup
    d = core.propose(Proposal("yaw", core.version + 3, proposed))
    assert d.reply.code == STALE and "based on v3" in d.reply.reason and not d.reply.accepted
    assert verify.calls == 0 and core.version == 0


def test_a_proposal_the_grammar_cannot_explain_is_rejected_with_the_verifiers_reason(setup):
    _, core, verify, _, _, _ = setup
    bad = core.model.copy()
    bad.add_symbol(bad.next_id(), "mug")          # no rule creates a mug out of nothing
    d = core.propose(Proposal("unknown", core.version, bad))
    assert d.reply.code == INVALID and "in-process verifier" in d.reply.reason and d.rules == ()
    assert core.version == 0 and not core.model.same_structure(bad)


def test_a_verdict_reached_on_an_older_model_commits_as_stale(setup):
    """The service verifies off the command worker; if another change landed in between,
    the earlier verdict must not be committed."""
    _, core, verify, _, proposed, _ = setup
    early = Proposal("a", 0, proposed)
    verdict = verify(core.model, proposed)
    assert core.propose(Proposal("b", 0, proposed)).reply.code == ACCEPTED
    d = core.commit(early, verdict)
    assert d.reply.code == STALE and core.version == 1


def test_attribute_updates_merge_without_a_new_version_and_survive_a_restart(setup):
    p, core, verify, _, _, tmp = setup
    sid = next(iter(core.model.symbols))
    u = core.update_attributes(AttributeUpdate("body", {sid: {"pose": "1 2 3"}}))
    assert u.version == 0 and core.model.symbols[sid].attributes["pose"] == "1 2 3"
    core.journal.sync()
    core.journal.close()
    again = ExecutiveCore(p.grammar, p.world, "", Journal(tmp), verify)
    assert again.model.symbols[sid].attributes["pose"] == "1 2 3"
    with pytest.raises(ProtocolError, match="stale"):
        again.update_attributes(AttributeUpdate("body", {sid: {"pose": "0"}}, base_version=7))
    with pytest.raises(ProtocolError, match="no symbol 999"):
        again.update_attributes(AttributeUpdate("body", {999: {"pose": "0"}}))
    assert again.model.symbols[sid].attributes["pose"] == "1 2 3"


def test_a_bad_mission_is_refused_with_the_reason_and_the_old_one_kept(setup):
    _, core, _, _, _, _ = setup
    old = core.mission_text
    ok, reason = core.set_mission("{\n\t999:robot(0,0)\n}\n")
    assert not ok and "999 is not a symbol of the world" in reason and core.mission_text == old
    ok, reason = core.set_mission("{ this is not AGGL")
    assert not ok and reason and core.mission_text == old
    ok, reason = core.set_mission("{\n\t1:robot(0,0)\n}\n")
    assert ok and core.mission_text.startswith("{")


def test_an_agent_acts_once_on_its_first_step_of_the_plan_for_the_model_it_holds(setup):
    """The agent SDK's view, without transport (agm.runtime.agent.AgentView)."""
    from agm.plans import Status
    from agm.runtime.agent import AgentView
    from agm.runtime.protocol import PlanMsg
    _, core, _, first, _, _ = setup
    view = AgentView({first.rule})
    assert view.behind and view.my_step() is None
    model = core.model.copy()
    view.see_model(model)
    stale_plan = PlanMsg(Status.SOLVED, [first], 1.0, model_version=model.version - 1)
    view.see_plan(stale_plan)
    assert view.behind and view.my_step() is None          # a plan for another version: wait
    view.see_plan(PlanMsg(Status.SOLVED, [first], 1.0, model_version=model.version))
    got = view.my_step()
    assert got is not None and got[1] == first and got[0] is not view.model and got[0] == model
    view.done = view.key(model.version, first)
    assert view.my_step() is None                           # handled: not twice
    assert AgentView({"someoneElsesRule"}).my_step() is None
    older = model.copy()
    older.version = model.version - 1
    assert not view.see_model(older) and view.model.version == model.version


def test_attribute_updates_survive_a_proposal_built_before_them(setup):
    """An agent's proposal carries the model as it saw it; a pose another agent updated
    meanwhile must not be overwritten by the older value (issue 10: the robot lost its pose)."""
    _, core, _, first, proposed, _ = setup
    robot = next(i for i, s in core.model.symbols.items() if s.type == "robot")
    core.update_attributes(AttributeUpdate("body", {robot: {"pose": "1 2 3", "name": "robby"}}))
    proposed.symbols[robot].attributes["name"] = "mugbot"      # the proposer's own change wins
    d = core.propose(Proposal("yaw", core.version, proposed))
    assert d.reply.code == ACCEPTED
    assert core.model.symbols[robot].attributes == {**proposed.symbols[robot].attributes, "pose": "1 2 3",
                                                    "name": "mugbot"}
    core.update_attributes(AttributeUpdate("body", {robot: {"pose": "4 5 6"}}))
    stale_view = core.structural.copy()          # what an agent saw at this version
    assert core.model.symbols[robot].attributes["pose"] == "4 5 6"
    assert stale_view.symbols[robot].attributes["pose"] == "1 2 3"


def test_a_verification_that_ran_out_of_time_is_a_timeout_reply_not_a_rejection(setup):
    from agm.runtime.protocol import TIMEOUT
    _, core, _, _, proposed, _ = setup
    d = core.commit(Proposal("yaw", core.version, proposed),
                    Verdict(False, "verification time limit reached", "planner service", timed_out=True))
    assert d.reply.code == TIMEOUT and not d.reply.accepted and "not verified" in d.reply.reason
    assert core.version == 0


def test_a_second_executive_on_the_same_journal_is_refused(setup):
    from agm.runtime.journal import JournalError
    p, core, verify, _, _, tmp = setup
    with pytest.raises(JournalError, match="in use by pid .*a second executive"):
        ExecutiveCore(p.grammar, p.world, "", Journal(tmp), verify)
    core.journal.close()
    assert ExecutiveCore(p.grammar, p.world, "", Journal(tmp), verify).resumed


def test_a_record_changed_on_disk_is_found_not_resumed_from(setup):
    """No checksums used to mean that a flipped digit resumed silently at the wrong version."""
    from agm.runtime.journal import JournalError
    p, core, verify, _, proposed, tmp = setup
    assert core.propose(Proposal("yaw", 0, proposed)).reply.code == ACCEPTED
    core.journal.close()
    path = tmp / "journal.jsonl"
    text = path.read_text()
    assert '"version":1' in text
    path.write_text(text.replace('"version":1', '"version":7'))
    with pytest.raises(JournalError, match=r"journal.jsonl:2: damaged record: its checksum does not match"):
        ExecutiveCore(p.grammar, p.world, "", Journal(tmp), verify)


def test_history_without_a_snapshot_or_journal_is_not_a_fresh_start(setup):
    """With journal and snapshot gone it used to restart at v0 although older segments held history."""
    from agm.runtime.journal import JournalError
    p, core, verify, first, proposed, tmp = setup
    core.journal.close()
    (tmp / "journal-00000005.jsonl").write_text((tmp / "journal.jsonl").read_text())
    (tmp / "journal.jsonl").unlink()
    with pytest.raises(JournalError, match="journal segments but no snapshot.json or journal.jsonl"):
        ExecutiveCore(p.grammar, p.world, "", Journal(tmp), verify)


def test_an_agent_that_saw_a_forged_model_far_ahead_recovers_on_asking_the_executive(setup):
    """A forged broadcast with a high version used to freeze every agent for good."""
    from agm.plans import Status
    from agm.runtime.agent import AgentView
    from agm.runtime.protocol import PlanMsg
    _, core, _, first, _, _ = setup
    view = AgentView({first.rule})
    real = core.model.copy()
    view.see_model(real)
    forged = real.copy()
    forged.version = 10**9
    view.see_model(forged)                                         # a broadcast: taken (newer)
    view.see_plan(PlanMsg(Status.SOLVED, [first], 1.0, model_version=real.version))
    assert view.behind and view.my_step() is None                  # frozen ...
    assert not view.see_model(real)                                # ... broadcasts cannot undo it,
    assert view.see_model(real, asked=True)                        # the executive's answer does
    assert view.my_step() is not None


POWER = """
switchOn : active(1)
{
    { l:lamp(0,0) p:power(0,0) l->p(in) }
    =>
    { l:lit(0,0) p:power(0,0) l->p(in) }
}
switchOff : active(1)
{
    { l:lit(0,0) }
    =>
    { l:lamp(0,0) }
}
cut : active(1)
{
    { p:power(0,0) }
    =>
    { p:off(0,0) }
}
"""


def _switched(model, sid, to):
    m = model.copy()
    m.symbols[sid].type = to
    return m


def test_racing_proposals_on_one_version_are_each_accepted_unless_they_overlap(tmp_path):
    """Agents racing for one version used to get one accepted and the rest stale, each
    stale agent trying again (issue 10: at 64 agents one got nothing in 30 s).  A proposal
    built on an older version whose change overlaps nothing changed since is the same
    change on the current version, verified there."""
    from conftest import grammar

    from agm.model import WorldModel
    g = grammar(POWER, "(power)\n(off)\n(lamp)\n(lit)")
    w = WorldModel()
    w.add_symbol(100, "power")
    for i in (1, 2):
        w.add_symbol(i, "lamp")
        w.add_link(i, 100, "in")
    verify = InProcess(g)
    core = ExecutiveCore(g, w, "{ 1:lit }", Journal(tmp_path), verify, recent_versions=3)
    v0 = core.model.copy()
    assert core.propose(Proposal("a", 0, _switched(v0, 1, "lit"))).reply.code == ACCEPTED        # v1
    d = core.propose(Proposal("b", 0, _switched(v0, 2, "lit")))      # built on v0, lamp 2: moved onto v1
    assert d.reply.code == ACCEPTED and d.rules == ("switchOn",) and core.version == 2
    assert [core.model.symbols[i].type for i in (1, 2)] == ["lit", "lit"]
    # two switching the same lamp: the second overlaps the first
    v2 = core.model.copy()
    assert core.propose(Proposal("c", 2, _switched(v2, 1, "lamp"))).reply.code == ACCEPTED       # v3
    d = core.propose(Proposal("d", 2, _switched(v2, 1, "lamp")))
    assert d.reply.code == STALE and "based on v2" in d.reply.reason and core.version == 3
    # a change that touches nothing changed since but no longer holds: stale, not invalid
    v3 = core.model.copy()
    assert core.propose(Proposal("e", 3, _switched(v3, 100, "off"))).reply.code == ACCEPTED      # v4: no power
    d = core.propose(Proposal("f", 3, _switched(v3, 1, "lit")))
    assert d.reply.code == STALE and "does not hold on v4" in d.reply.reason, d.reply.reason
    # a base older than the versions kept is stale, as is one from the future
    assert core.propose(Proposal("g", 0, _switched(v0, 2, "lamp"))).reply.code == STALE
    assert core.propose(Proposal("h", 9, _switched(v3, 2, "lamp"))).reply.code == STALE
    assert core.version == 4
    core.journal.close()
    again = ExecutiveCore(g, w, "", Journal(tmp_path), verify)
    assert again.model.to_dict() == core.model.to_dict()
    history = again.journal.history()
    assert [r["detail"]["base_version"] for r in history if r["kind"] == "proposal"] == [0, 0, 2, 3]


def test_the_agents_back_off_grows_while_stale_and_relaxes_without_contention():
    """Agents used to retry a stale proposal at once, all together (issue 10)."""
    import random
    import time

    from agm.runtime.agent import Backoff
    b = Backoff(random.Random(1), first=0.01, cap=0.08, half_life=0.05)
    assert b.after("accepted") == 0.0                               # no contention: no pause
    waits = [b.after("stale") for _ in range(5)]
    assert b.window == pytest.approx(0.08, rel=0.05) and all(0 <= w <= 0.081 for w in waits)
    b.after("accepted")
    assert b.window > 0.07                                          # a winner's window does not collapse
    time.sleep(0.5)                                                 # ten half-lives without a stale reply
    b.after("accepted")
    assert b.window < 0.001


# -- group commit (issue 10: one fsync, one broadcast and one replan per accepted proposal) --------

LAMPS = """
switchOn : active(1)
{
    { l:lamp(0,0) }
    =>
    { l:lit(0,0) }
}
switchOff : active(1)
{
    { l:lit(0,0) }
    =>
    { l:lamp(0,0) }
}
"""


def _lamps(tmp_path, n: int = 8):
    """A core on a room of ``n`` lamps (ids 1..n, room 100), and its verification."""
    from conftest import grammar

    from agm.model import WorldModel
    g = grammar(LAMPS, "(room)\n(lamp)\n(lit)")
    w = WorldModel()
    w.add_symbol(100, "room")
    for i in range(1, n + 1):
        w.add_symbol(i, "lamp", {"watts": "40"})
        w.add_link(i, 100, "in")
    verify = InProcess(g)
    return g, w, verify, ExecutiveCore(g, w, "{ 100:room }", Journal(tmp_path, snapshot_every=1000), verify)


def _fsyncs(monkeypatch, fail: bool = False) -> list[int]:
    """The fsyncs the journal makes from now on (fail: each raises ENOSPC, a full disk)."""
    import errno
    import os
    calls: list[int] = []
    real = os.fsync

    def fsync(fd):
        calls.append(fd)
        if fail:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd)
    monkeypatch.setattr(os, "fsync", fsync)
    return calls


def test_proposals_verified_on_the_tentative_head_commit_as_one_batch_with_one_fsync(tmp_path, monkeypatch):
    """Five agents switch five lamps, all on v0: each is verified on the model the ones
    before it will make (not waiting for their commit), all are journaled, one fsync makes
    them durable, and only then are they answered, accepted, v1 to v5."""
    g, w, verify, core = _lamps(tmp_path)
    head = Head(core)
    v0 = core.model.copy()
    fsyncs = _fsyncs(monkeypatch)
    verified = [head.verify(Proposal(f"a{i}", 0, _switched(v0, i, "lit")), verify) for i in range(1, 6)]
    assert [v.on for v in verified] == [0, 1, 2, 3, 4] and head.version == 5
    assert all(head.known(v) for v in range(6)) and not head.known(6)     # not stale on the head
    provisional = [core.stage(v.proposal, v.verdict, v.seconds, v.on) for v in verified]
    assert [d.reply.code for d in provisional] == [ACCEPTED] * 5 and core.version == 5
    assert fsyncs == [] and core.journal.pending == 5 and core.staged == 5    # written, not yet durable
    s = core.sync()
    assert len(fsyncs) == 1 and core.journal.pending == 0 and core.staged == 0
    assert [(d.agent, d.reply.code, d.reply.version) for d in s.decisions] == \
        [(f"a{i}", ACCEPTED, i) for i in range(1, 6)]
    assert all(d.rules == ("switchOn",) for d in s.decisions) and s.error is None
    assert core.sync().decisions == () and len(fsyncs) == 1          # nothing staged: no fsync
    core.journal.close()
    again = ExecutiveCore(g, w, "", Journal(tmp_path), verify)
    assert again.version == 5 and [again.model.symbols[i].type for i in range(1, 9)] == ["lit"] * 5 + ["lamp"] * 3
    assert [r["detail"]["base_version"] for r in again.journal.history() if r["kind"] == "proposal"] == [0] * 5


def test_the_head_verifies_on_the_structure_its_last_valid_verdict_left(tmp_path):
    """Each valid verdict's state is handed back with the head's model (nothing is
    converted or compared); an invalid one leaves the head as it was, and a head started
    again after a lost batch has none."""
    _, _, verify, core = _lamps(tmp_path)
    head, v0 = Head(core), core.model.copy()
    a = head.verify(Proposal("a", 0, _switched(v0, 1, "lit")), verify)
    b = head.verify(Proposal("b", 0, _switched(v0, 2, "lit")), verify)         # moved onto v1
    assert a.verdict.valid and b.verdict.valid and verify.known == [None, a.verdict.state]
    want = State.from_model(head.model)
    assert (head.state.types, head.state.links) == (want.types, want.links)
    c = head.verify(Proposal("c", 2, _switched(head.model, 100, "lamp")), verify)   # no rule makes a room a lamp
    assert not c.verdict.valid and verify.known[-1] is b.verdict.state and head.state is b.verdict.state
    head.broken(b.epoch)
    d = head.verify(Proposal("d", 0, _switched(v0, 3, "lit")), verify)
    assert d.verdict.valid and d.on == 0 and verify.known[-1] is None


def test_a_failed_fsync_accepts_nothing_of_its_batch_and_the_head_starts_again_from_the_journal(tmp_path,
                                                                                                 monkeypatch):
    """The disk fills before a batch is synced: every proposal of it is answered
    unavailable, its attribute updates are dropped, the core is back at the last durable
    version, what was verified on the lost head is stale, and once there is space the next
    proposal is accepted; a restart finds exactly what was acknowledged."""
    g, w, verify, core = _lamps(tmp_path)
    assert core.propose(Proposal("first", 0, _switched(core.model, 8, "lit"))).reply.code == ACCEPTED    # v1
    durable = core.model.to_dict()
    head, v1 = Head(core), core.model.copy()
    verified = [head.verify(Proposal(f"a{i}", 1, _switched(v1, i, "lit")), verify) for i in (1, 2, 3)]
    for v in verified[:2]:
        core.stage(v.proposal, v.verdict, v.seconds, v.on)
    core.update_attributes(AttributeUpdate("body", {8: {"watts": "60"}}))
    core.stage(verified[2].proposal, verified[2].verdict, verified[2].seconds, verified[2].on)
    assert core.version == 4
    journal = tmp_path / "journal.jsonl"
    fsyncs = _fsyncs(monkeypatch, fail=True)
    s = core.sync()
    assert len(fsyncs) == 1
    assert [(d.reply.code, d.reply.version) for d in s.decisions] == [(UNAVAILABLE, 1)] * 3
    assert all("cannot be made durable (No space left on device)" in d.reply.reason for d in s.decisions)
    assert s.updates == () and s.dropped == 1 and s.error is not None
    assert core.version == 1 and core.model.to_dict() == durable and set(core.recent) == {0, 1}
    assert journal.read_bytes().endswith(b"\n") and journal.read_bytes().count(b"\n") == 2   # init, first
    monkeypatch.undo()                                                          # space is back
    late = head.verify(Proposal("late", 1, _switched(v1, 4, "lit")), verify)    # on the lost head (v4)
    assert late.on == 4
    d = core.commit(late.proposal, late.verdict, late.seconds, late.on)
    assert d.reply.code == STALE and "not accepted after all" in d.reply.reason and core.version == 1
    for v in verified:
        head.broken(v.epoch)                  # the service does, for each verified valid but not accepted
    again = head.verify(Proposal("again", 1, _switched(v1, 4, "lit")), verify)
    assert again.on == 1 and head.epoch == 1
    assert core.commit(again.proposal, again.verdict, again.seconds, again.on).reply.code == ACCEPTED
    core.journal.close()
    restarted = ExecutiveCore(g, w, "", Journal(tmp_path), verify)
    assert restarted.version == 2
    assert [restarted.model.symbols[i].type for i in (1, 2, 3, 4, 8)] == ["lamp"] * 3 + ["lit", "lit"]
    assert restarted.model.symbols[8].attributes["watts"] == "40"


def test_an_attribute_update_the_head_has_not_seen_survives_a_proposal_moved_onto_the_head(tmp_path):
    """The verify worker's head lags behind attribute updates (it only needs structure);
    a proposal moved onto a tentative version must still keep an update made since its
    base: it is merged with its own base at commit, not with the head."""
    _, _, verify, core = _lamps(tmp_path)
    head, v0 = Head(core), core.model.copy()
    core.update_attributes(AttributeUpdate("body", {2: {"watts": "60"}}))       # the head does not see it
    a = head.verify(Proposal("a", 0, _switched(v0, 1, "lit")), verify)
    core.stage(a.proposal, a.verdict, a.seconds, a.on)
    b = head.verify(Proposal("b", 0, _switched(v0, 3, "lit")), verify)          # moved onto the tentative v1
    assert b.on == 1 and b.verdict is not None and b.verdict.valid
    core.stage(b.proposal, b.verdict, b.seconds, b.on)
    s = core.sync()
    assert [d.reply.code for d in s.decisions] == [ACCEPTED, ACCEPTED] and len(s.updates) == 1
    assert core.version == 2 and core.model.symbols[2].attributes["watts"] == "60"
    assert [core.model.symbols[i].type for i in (1, 2, 3)] == ["lit", "lamp", "lit"]
    # two on one base switching the same lamp: the second overlaps the first, on the head too
    c = head.verify(Proposal("c", 2, _switched(core.model, 1, "lamp")), verify)
    d = head.verify(Proposal("d", 2, _switched(core.model, 1, "lamp")), verify)
    assert c.on == 2 and d.verdict is None
    decisions = [core.stage(v.proposal, v.verdict, v.seconds, v.on) for v in (c, d)]
    assert [x.reply.code for x in decisions] == [ACCEPTED, STALE] and "based on v2" in decisions[1].reply.reason
    core.sync()
