"""The AGM loop as real processes over real Zenoh on loopback.

Each stack is ``agm up`` on a settings file written for the test (a free port,
its own state directory), started in its own process group so that teardown
can always kill everything it started (tests/harness.py).  The long kill -9
and secure-profile tests are marked ``slow``: ``make test`` runs them, plain
``pytest`` does not (``-m slow`` runs only them).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from harness import GRAMMARS, ROOT, Stack, agent, executive, free_port, planner, sync

from agm.model import WorldModel
from agm.runtime.journal import Journal, JournalError
from agm.runtime.protocol import (
    AttributeUpdate,
    Keys,
    Proposal,
    ProtocolError,
    decode_attributes,
    decode_mission_reply,
    decode_plan,
    decode_proposal,
    decode_proposal_reply,
    encode_attributes,
    encode_mission,
    encode_plan_request,
    encode_proposal,
    pack,
)
from agm.worldio import load_world

RULES = {
    "navigator": ["modelYaw", "approachObstacle"],
    "walls": ["lookFirstWall", "modelWall", "lookNextWall", "modelLastWall"],
    "objects": ["detectObstacle", "modelTable", "detectObjectInTable", "modelMugInTable"],
}
ALL_RULES = sorted(r for rs in RULES.values() for r in rs)

zenoh = pytest.importorskip("zenoh")
from agm.runtime.node import Node


def mug(agents: dict[str, list[str]] = RULES, planners: int = 1, delay: float = 0.0, snapshot_every: int = 5,
        planner_timeout: float = 5.0) -> list[dict]:
    """The mug stack's components (the router is the Stack's): an executive on the paper's
    grammar, world and mission, ``planners`` planner services, one agent per ``agents`` entry."""
    return ([executive(snapshot_every=snapshot_every, planner_timeout=planner_timeout)]
            + [planner(name="planner" if i == 0 else f"planner{i + 1}") for i in range(planners)]
            + [agent(name, rules, delay=delay) for name, rules in agents.items()])


@pytest.fixture(scope="module")
def mug_stack(tmp_path_factory):
    with Stack(tmp_path_factory.mktemp("mug"), "mugbot", mug()) as st:
        yield st


# -- protocol (no processes) ----------------------------------------------------------

def _raises_field(fn, payload, field):
    with pytest.raises(ProtocolError) as e:
        fn(payload)
    assert e.value.field == field, str(e.value)
    return str(e.value)


def test_protocol_errors_name_the_field():
    good = WorldModel.from_dict({"symbols": [{"id": 1, "type": "robot"}]})
    p = encode_proposal(Proposal("a", 0, good))
    assert decode_proposal(p).model.symbols[1].type == "robot"
    _raises_field(decode_proposal, b"", "proposal")
    _raises_field(decode_proposal, b"\xc1\x00garbage", "proposal")
    _raises_field(decode_proposal, p[: len(p) // 2], "proposal")
    _raises_field(decode_proposal, pack([1, 2]), "proposal")
    _raises_field(decode_proposal, pack({"agent": "a", "model": good.to_dict()}), "proposal.base_version")
    _raises_field(decode_proposal, pack({"agent": "a", "base_version": "0", "model": {}}), "proposal.base_version")
    _raises_field(decode_proposal, pack({"agent": "a", "base_version": True, "model": {}}), "proposal.base_version")
    bad = {"agent": "a", "base_version": 0, "model": {"symbols": [{"id": 1, "type": 5}]}}
    assert "expected str" in _raises_field(decode_proposal, pack(bad), "proposal.model.symbols[0].type")
    bad["model"] = {"symbols": [{"id": 1, "type": "r"}], "links": [{"src": 1, "dst": 9, "label": "in"}]}
    assert "missing symbol 9" in _raises_field(decode_proposal, pack(bad), "proposal.model.links[0]")
    _raises_field(decode_attributes, pack({"agent": "a", "symbols": [{"id": "x"}]}), "attributes.symbols[0].id")
    _raises_field(decode_attributes, pack({"agent": "a", "symbols": [{"id": 1, "attributes": {"k": 3}}]}),
                  "attributes.symbols[0].attributes.k")
    _raises_field(decode_attributes, pack({"agent": "a"}), "attributes")
    _raises_field(decode_plan, pack({"model_version": 1, "status": "solved",
                                     "steps": [{"rule": "r", "params": {"x": "1"}}]}), "plan.steps[0].params")
    _raises_field(decode_proposal_reply, pack({"accepted": True, "version": 1, "code": "maybe"}),
                  "proposal_reply.code")
    u = AttributeUpdate("a", {1: {"pose": "0,0"}}, base_version=3)
    assert decode_attributes(encode_attributes(u)) == u
    with pytest.raises(ProtocolError):
        Keys("two/robots")
    assert Keys("r1").model != Keys("r2").model and not Keys("r2").model.startswith(Keys("r1").prefix + "/")


def test_journal_recovers_last_record_and_drops_a_torn_tail(tmp_path):
    j = Journal(tmp_path, snapshot_every=3)
    for v in range(5):
        j.append("proposal", {"model": {"version": v, "symbols": [], "links": []}, "mission": "m"})
    j.close()
    with open(tmp_path / "journal.jsonl", "ab") as f:
        f.write(b'{"seq": 6, "model": {"ver')  # a crash mid-write: never acknowledged
    j2 = Journal(tmp_path, snapshot_every=3)
    rec = j2.recover()
    assert rec["seq"] == 5 and rec["model"]["version"] == 4
    j2.append("proposal", {"model": {"version": 5, "symbols": [], "links": []}, "mission": "m"})
    j2.close()
    assert Journal(tmp_path).recover()["model"]["version"] == 5
    (tmp_path / "journal.jsonl").write_bytes(b"not json\n" + b'{"seq": 9}\n')
    with pytest.raises(JournalError):
        Journal(tmp_path).recover()


# -- the loop over the wire ----------------------------------------------------------------

def test_mug_mission_completes_over_the_wire(mug_stack):
    st = mug_stack
    plan = st.achieved(timeout=40)   # a failing test's report shows the stack's log (conftest.py)
    m = st.model()
    types = sorted(s.type for s in m.symbols.values())
    assert types == ["mug", "robot", "room", "table", "wall", "wall", "wall", "wall"]
    by_type = {s.type: s.id for s in m.symbols.values()}
    assert (by_type["mug"], by_type["table"], "in") in m.links
    assert (by_type["table"], by_type["room"], "in") in m.links
    assert m.version == 14 and plan.model_version == 14 and plan.steps == []
    assert st.versions == sorted(st.versions)
    accepted = [e for e in st.events if e["event"] == "proposal_accepted"]
    assert {e["detail"]["agent"] for e in accepted} <= set(RULES)

    out = st.cli("status", "--json")
    assert out.returncode == 0, out.stderr
    status = json.loads(out.stdout)
    assert status["robot"] == "mugbot" and status["version"] == 14 and status["mission_achieved"] is True
    comps = {c["name"]: c for c in status["components"]}
    assert set(comps) == {"router", "executive", "planner", *RULES}
    assert all(c["alive"] and c["pid"] for c in comps.values())
    out = st.cli("model", "--json")
    assert json.loads(out.stdout)["version"] == 14
    out = st.cli("plan-show", "--json")
    assert json.loads(out.stdout)["mission_achieved"] is True


def test_mug_mission_completes_with_peers(tmp_path):
    """Peer mode: components talk directly (lower latency), the router only introduces them."""
    with Stack(tmp_path, "peerbot", mug(), mode="peer") as st:
        plan = st.achieved(timeout=40)
        m = st.model()
        assert m.version == 14 and plan.steps == []
        assert sorted(s.type for s in m.symbols.values()) == ["mug", "robot", "room", "table"] + ["wall"] * 4
        assert st.versions == sorted(st.versions)


def test_forbidden_and_stale_proposals_are_rejected(mug_stack, tmp_path):
    st = mug_stack
    st.achieved()
    m = st.model()
    # The robot turns into a table: no rule retypes a robot.
    bad = m.copy()
    bad.symbols[1].type = "table"
    (tmp_path / "bad.json").write_text(json.dumps(bad.to_dict()))
    out = st.cli("propose", str(tmp_path / "bad.json"), "--json")
    r = json.loads(out.stdout)
    assert out.returncode == 1 and r["code"] == "invalid" and not r["accepted"]
    assert "robot" in r["reason"] and "table" in r["reason"], r["reason"]
    assert r["version"] == m.version
    # A proposal based on an old version is stale, whatever it holds.
    a = st.ask(st.keys.proposal("pytest"), encode_proposal(Proposal("pytest", m.version - 1, m)))
    r = decode_proposal_reply(a.payload)
    assert r.code == "stale" and not r.accepted and r.version == m.version
    assert st.model().version == m.version


def test_garbage_payloads_get_errors_and_the_executive_stays_up(mug_stack):
    st = mug_stack
    st.achieved()
    pid = st.pids()["executive"]
    v = st.model().version
    good = encode_proposal(Proposal("pytest", v, st.model()))
    cases = {
        b"\xc1\xc1\xc1": "proposal",
        good[:-7]: "proposal",
        pack(["not", "a", "map"]): "proposal",
        pack({"agent": "pytest", "base_version": v, "model": {"symbols": [{"id": "one", "type": "robot"}]}}):
            "proposal.model.symbols[0].id",
        pack({"agent": 7, "base_version": v, "model": {}}): "proposal.agent",
    }
    for payload, field in cases.items():
        r = decode_proposal_reply(st.ask(st.keys.proposal("pytest"), payload).payload)
        assert r.code == "malformed" and r.reason.startswith(field), (field, r.reason)
    # No payload at all: a proposal query without a body.
    r = decode_proposal_reply(st.ask(st.keys.proposal("pytest"), b"").payload)
    assert r.code == "malformed"
    # Mission: garbage and a mission that does not parse.
    r = decode_mission_reply(st.ask(st.keys.mission, b"\x00\xff garbage").payload)
    assert not r["accepted"] and r["reason"]
    r = decode_mission_reply(st.ask(st.keys.mission, encode_mission("{ 1:robot 2:nosuchtype 1->2(in) }")).payload)
    assert not r["accepted"] and "nosuchtype" in r["reason"]
    # Attributes: puts have no reply; the executive logs them and says so in an event.
    n = len(st.events)
    for payload in (b"\xc1", pack({"agent": "pytest", "symbols": [{"id": 999, "attributes": {"a": "b"}}]}),
                    pack({"symbols": "all"})):
        st.node.put(st.keys.attributes("pytest"), payload)
    st.wait(lambda: sum(e["event"] == "attributes_rejected" for e in st.events[n:]) >= 3, 5,
            "three attributes_rejected events")
    assert any("999" in e["detail"]["reason"] for e in st.events[n:] if e["event"] == "attributes_rejected")
    assert st.model().version == v and st.pids()["executive"] == pid


def test_attribute_updates_apply_without_a_new_version(mug_stack):
    st = mug_stack
    st.achieved()
    v = st.model().version
    seen = []
    st.subscribe(st.keys.model_attributes, lambda s: seen.append(decode_attributes(s.payload.to_bytes())))
    st.node.put(st.keys.attributes("pytest"), encode_attributes(AttributeUpdate("pytest", {1: {"pose": "1.5,2,0"}},
                                                                      {(8, 7, "in"): {"confidence": "0.9"}})))
    m = st.wait(lambda: (m := st.model()) and m.symbols[1].attributes.get("pose") == "1.5,2,0" and m, 5,
                "the attribute update")
    assert m.version == v and m.links[(8, 7, "in")].attributes == {"confidence": "0.9"}
    st.wait(lambda: seen, 3, "the republished update on model/attributes")
    assert seen[0].version == v and seen[0].symbols == {1: {"pose": "1.5,2,0"}}


def test_mission_changes_at_run_time(mug_stack, tmp_path):
    st = mug_stack
    st.achieved()
    out = st.cli("mission", "--json")
    assert "mug" in json.loads(out.stdout)["text"]
    f = tmp_path / "walls.aggt"
    f.write_text("{\n 1:robot\n r:room\n w:wall\n 1->r(in)\n r->w(wall)\n}\n")
    n = len(st.events)
    out = st.cli("mission", str(f), "--json")
    assert out.returncode == 0 and json.loads(out.stdout)["accepted"], out.stdout + out.stderr
    st.wait(lambda: any(e["event"] == "mission_changed" for e in st.events[n:]), 5, "mission_changed")
    plan = st.wait(lambda: (p := st.plan()) and p.mission_achieved and p, 5, "the new plan")
    assert plan.steps == []
    assert "wall" in json.loads(st.cli("mission", "--json").stdout)["text"]


def test_fallback_planning_and_missing_agents(tmp_path):
    """No planner service: the executive plans in-process and says so; rules no
    live agent implements are reported."""
    with Stack(tmp_path, "lonely", mug({"yaw": ["modelYaw"]}, planners=0, planner_timeout=1.0)) as st:
        p = st.wait(lambda: (p := st.plan()) and p.model_version == 1 and p, 20, "plan for v1")
        assert p.planner == "in-process" and len(p.steps) == 13
        assert p.missing_agents == sorted(set(ALL_RULES) - {"modelYaw"})
        # Startup events may predate our subscription: replan once more (same mission) and watch.
        n = len(st.events)
        r = decode_mission_reply(st.ask(st.keys.mission,
                                        encode_mission((GRAMMARS / "mug-mission.aggt").read_text())).payload)
        assert r["accepted"], r
        st.wait(lambda: {"planner_fallback", "agents_missing"} <= {e["event"] for e in st.events[n:]}, 10,
                "planner_fallback and agents_missing events")
        time.sleep(0.5)  # kept: what is tested is that nothing happens (no agent can do the next step)
        assert st.model().version == 1  # nobody can do the next step


@pytest.mark.slow
def test_kill9_executive_resumes_at_the_same_version(tmp_path):
    with Stack(tmp_path, "crashbot", mug(delay=0.25, snapshot_every=3)) as st:
        st.wait(lambda: (m := st.model(timeout=0.5)) is not None and m.version >= 5, 30, "model v5")
        old = st.pids()["executive"]
        os.kill(old, signal.SIGKILL)
        killed_at = max(st.versions)
        st.wait(lambda: st.pids().get("executive") not in (None, old), 15, "the launcher to restart it")
        st.wait(lambda: any(e["event"] == "resumed" for e in st.events), 15, "the resumed event")
        resumed = next(e for e in st.events if e["event"] == "resumed")
        assert resumed["version"] >= killed_at
        st.achieved(timeout=40)
        m = st.model()
        assert m.version == 14  # 14 steps, each applied exactly once
        assert sorted(s.type for s in m.symbols.values()) == ["mug", "robot", "room", "table"] + ["wall"] * 4
        assert st.versions == sorted(st.versions), st.versions
        # The journal (snapshot + records) holds consecutive versions, none twice.
        history = Journal(st.state_dir / "executive").history()
        assert [r["seq"] for r in history] == list(range(1, len(history) + 1))
        vs = [r["change"]["version"] for r in history if r["kind"] == "proposal"]
        assert vs == list(range(1, 15))


# -- robustness: bad payloads on every key, kill -9 of planner and agent ------------------------

def _err_code(answer) -> str:
    from agm.runtime.protocol import unpack
    assert not answer.ok, answer.payload[:200]
    return unpack(answer.payload, "error")["code"]


def test_garbage_on_every_key_keeps_every_service_up(mug_stack):
    """Planner queryables answer garbage with an error reply; garbage put on the keys the
    services subscribe to (model, model/attributes, plan, attributes) is dropped with a log
    line; every process keeps its pid and still answers."""
    from agm.runtime.protocol import decode_agent_info, decode_plan, encode_plan_request, encode_verify_request
    st = mug_stack
    st.achieved()
    pids = st.pids()
    m = st.model()
    good_plan = encode_plan_request(m, (GRAMMARS / "mug-mission.aggt").read_text())
    garbage = [b"", b"\xc1\xc1", good_plan[:-9], pack([1, 2, 3]), pack({"model": "nope", "mission": 5}),
               pack({"model": m.to_dict(), "mission": "{ 1:robot }", "mode": "fastest"}),
               pack({"current": m.to_dict(), "proposed": {"symbols": [{"id": 1}]}}),
               pack({"current": m.to_dict(), "proposed": m.to_dict(), "time_limit": "soon"})]
    for key in (st.keys.planner_plan, st.keys.planner_verify):
        for payload in garbage:
            assert _err_code(st.ask(key, payload)) == "malformed", (key, payload[:40])
    # mission: wrong types in a decodable map
    r = decode_mission_reply(st.ask(st.keys.mission, pack({"text": 5})).payload)
    assert not r["accepted"] and r["reason"].startswith("mission.text")
    # agent declarations ignore a request body
    a = st.ask(st.keys.agent_info("walls"), b"\xc1garbage")
    assert decode_agent_info(a.payload)["rules"] == sorted(RULES["walls"])
    # puts: subscribers drop them and say so
    for key in (st.keys.model, st.keys.model_attributes, st.keys.plan):
        for payload in (b"\xc1", pack({"version": "x"}), pack({"model_version": 1, "status": "solved",
                                                             "steps": "all"}), pack(["list"])):
            st.node.put(key, payload)
    dropped = [f"{who}: dropped a bad sample on agm/mugbot/{key}:"
               for who, key in (("planner", "model"), ("walls", "model/attributes"), ("objects", "plan"))]
    st.wait(lambda: all(line in st.log() for line in dropped), 10, f"the log lines {dropped}")
    log = st.log()
    for line in dropped:
        assert line in log, line
    assert st.pids() == pids
    # ... and everything still answers: planner, verifier, executive, agents' copies of the model
    p = decode_plan(st.ask(st.keys.planner_plan, good_plan).payload)
    assert p.mission_achieved and p.model_version == m.version
    a = st.ask(st.keys.planner_verify, encode_verify_request(m, m))
    assert a.ok
    assert st.model().version == m.version
    assert json.loads(st.cli("status", "--json").stdout)["version"] == m.version


def _current_agent(st) -> tuple[str, int] | None:
    p = st.plan(timeout=0.5)
    if p is None or not p.steps:
        return None
    return next(n for n, rs in RULES.items() if p.steps[0].rule in rs), p.model_version


@pytest.mark.slow
def test_kill9_planner_and_agent_mid_run(tmp_path):
    with Stack(tmp_path, "killbot", mug(delay=0.4, snapshot_every=4)) as st:
        st.wait(lambda: (m := st.model(timeout=0.5)) is not None and m.version >= 3, 30, "model v3")
        old = st.pids()["planner"]
        os.kill(old, signal.SIGKILL)
        st.wait(lambda: st.pids().get("planner") not in (None, old), 15, "the planner to be restarted")
        # the agent whose step is next, killed while it "acts" (delay 0.4 s)
        name, v = st.wait(lambda: (c := _current_agent(st)) and c[1] >= 6 and c, 30, "a plan for v6+")
        victim = st.pids()[name]
        os.kill(victim, signal.SIGKILL)
        n_killed = len(st.events)
        st.wait(lambda: st.pids().get(name) not in (None, victim), 15, f"{name} to be restarted")
        st.achieved(timeout=45)
        m = st.model()
        assert m.version == 14
        assert st.versions == sorted(st.versions) and len(set(st.versions)) == len(st.versions), st.versions
        history = Journal(st.state_dir / "executive").history()
        assert [r["change"]["version"] for r in history if r["kind"] == "proposal"] == list(range(1, 15))
        later = st.events[n_killed:]
        # the restarted agent fetched model and plan and did its step
        assert any(e["event"] == "proposal_accepted" and e["detail"]["agent"] == name for e in later), later
        # the restarted planner serves plans again (not the executive's fallback)
        assert any(e["event"] == "plan" and e["detail"]["planner"] == "planner" for e in later)
        launcher = st.launcher_state()
        restarts = {c["name"]: c["restarts"] for c in launcher["components"]}
        assert restarts["planner"] == 1 and restarts[name] == 1 and restarts["executive"] == 0


# -- two robots on one router -----------------------------------------------------------------

def test_two_robots_on_one_router_never_mix(mug_stack, tmp_path):
    from agm.aggl import load_grammar
    from agm.rewrite import Engine
    from agm.runtime.agent import apply_step_to_model
    a = mug_stack
    a.achieved()
    va, n_a = a.model().version, len(a.versions)
    with Stack(tmp_path, "otherbot", mug({}, planners=0, planner_timeout=0.5), endpoint=a.endpoint) as b:
        plan = b.wait(lambda: (p := b.plan()) and p.status == "solved" and p, 20, "otherbot's plan")
        mb = b.model()
        assert mb.version == 0 and plan.model_version == 0 and not plan.mission_achieved
        nxt = apply_step_to_model(Engine(load_grammar(GRAMMARS / "mug.aggl")), mb, plan.steps[0])
        r = decode_proposal_reply(b.ask(b.keys.proposal("pytest"), encode_proposal(Proposal("pytest", 0, nxt))).payload)
        assert r.accepted and r.version == 1, r
        b.wait(lambda: 1 in b.versions, 5, "otherbot's model v1 broadcast")
        # robot A saw nothing of it, and B's proposal key never reaches A's executive
        assert a.model().version == va and len(a.versions) == n_a
        r = decode_proposal_reply(a.ask(a.keys.proposal("pytest"), encode_proposal(Proposal("pytest", 0, nxt))).payload)
        assert r.code == "stale" and r.version == va
        assert b.model().version == 1
        alive_a = a.node.alive()
        alive_b = b.node.alive()
        assert alive_a and all(k.startswith("agm/mugbot/alive/") for k in alive_a)
        assert alive_b == ["agm/otherbot/alive/executive/executive"]
        assert all(e["source"] == "executive" and e["version"] <= 1 for e in b.events)


# -- introspection with zenoh-cli -----------------------------------------------------------------

def _zenoh_cli(st, *args: str) -> list[str]:
    exe = Path(sys.executable).parent / "zenoh"
    if not exe.exists():
        pytest.skip("zenoh-cli is not installed (pip install zenoh-cli)")
    out = subprocess.run([str(exe), "--mode", "client", "--connect", st.endpoint, *args], capture_output=True,
                         text=True, timeout=30)
    assert out.returncode == 0, out.stderr
    return out.stdout.splitlines()


def test_zenoh_cli_reads_model_plan_liveliness_and_admin_space(mug_stack):
    st = mug_stack
    st.achieved()
    # the exact commands of docs/protocol.md
    (line,) = _zenoh_cli(st, "get", "-s", "agm/mugbot/model", "--decoder", "msgpack")
    model = json.loads(line)
    assert model["version"] == 14 and {s["type"] for s in model["symbols"]} >= {"robot", "mug", "table"}
    (line,) = _zenoh_cli(st, "get", "-s", "agm/mugbot/plan", "--decoder", "msgpack", "--line", "{key} {value}")
    key, _, value = line.partition(" ")
    assert key == "agm/mugbot/plan" and json.loads(value)["mission_achieved"] is True
    alive = [json.loads(x) for x in _zenoh_cli(st, "liveliness", "get", "-k", "agm/mugbot/alive/**")]
    assert {x["key"] for x in alive} >= {"agm/mugbot/alive/router/router", "agm/mugbot/alive/executive/executive",
                                         "agm/mugbot/alive/planner/planner", "agm/mugbot/alive/agent/walls"}
    assert all(x["status"] == "ALIVE" for x in alive)
    # the router's admin space answers
    lines = _zenoh_cli(st, "get", "-s", "@/*/router", "--decoder", "json", "--line", "{key} {value}")
    assert lines, "the admin space did not answer"
    key, _, value = lines[0].partition(" ")
    assert key.startswith("@/") and key.endswith("/router")
    assert st.endpoint in json.loads(value)["locators"]
    keys = _zenoh_cli(st, "get", "-s", "@/**", "--decoder", "base64", "--line", "{key}")
    assert any(k.endswith("/router/queryable/agm/mugbot/proposal/*") for k in keys)


# -- the secure profile: TLS, user/password, access control ----------------------------------------

@pytest.mark.slow
def test_secure_profile_denies_unlisted_proposals_and_forged_models(tmp_path):
    pytest.importorskip("cryptography")
    from agm.runtime.secrets import make_secrets
    secrets = tmp_path / "secrets"
    users = ["executive", "planner", "navigator", "walls", "objects", "operator", "intruder"]
    pw = make_secrets(secrets, users)           # a throwaway CA, certificate and passwords
    endpoint = f"tls/localhost:{free_port()}"

    def login(user: str, password: str | None = None) -> dict:
        return {"tls_root_ca": str(secrets / "ca.pem"), "user": user, "password": password or pw[user]}

    with Stack(tmp_path, "mug", settings=ROOT / "configs" / "mug-secure.toml", endpoint=endpoint,
               env={"AGM_SECRETS_DIR": str(secrets)}, security=login("operator")) as st:
        sessions = []
        try:
            st.achieved(timeout=40)
            m = st.model()
            assert m.version == 14
            out = st.cli("status", "--json")              # agm tools log in as "operator"
            assert out.returncode == 0 and json.loads(out.stdout)["version"] == 14, out.stdout + out.stderr
            forged = m.copy()
            forged.version = 99
            forged.symbols[1].type = "table"
            n = len(st.versions)
            seen_by_agent_user = []
            watcher = Node("mug", {"mode": "client", "connect": [endpoint], **login("objects")}, "tool", "w",
                           token=False)
            sessions.append(watcher)
            watcher.subscribe(st.keys.model, lambda s: seen_by_agent_user.append(s.payload.to_bytes()))
            sync(watcher)                                 # the router routes the model to it from now on
            # an authenticated but unlisted user, an agent, and the operator: none may publish the model;
            # only agents may propose
            for user in ("intruder", "walls", "operator"):
                node = Node("mug", {"mode": "client", "connect": [endpoint], **login(user)}, "tool", f"t-{user}",
                            token=False)
                sessions.append(node)
                node.put(st.keys.model, encode_model_bytes(forged))
                if user != "walls":
                    assert node.get(st.keys.proposal(user), encode_proposal(Proposal(user, 14, forged)),
                                    timeout=1.0) == []
            r = decode_proposal_reply(sessions[2].get_one(st.keys.proposal("walls"), encode_proposal(
                Proposal("walls", 14, forged)), timeout=5.0).payload)
            assert r.code == "invalid"                    # a listed agent is heard (and the grammar says no)
            time.sleep(0.5)   # kept: what is tested is that nothing arrives; this is the time it had to
            assert len(st.versions) == n and seen_by_agent_user == [], "a forged model was delivered"
            assert st.model().version == 14 and st.model().symbols[1].type == "robot"
            # the intruder cannot even read
            assert sessions[1].get(st.keys.model, timeout=1.0) == []
            # a wrong password never gets a session
            with pytest.raises(Exception):  # noqa: B017 - zenoh raises its own untyped error
                Node("mug", {"mode": "client", "connect": [endpoint], "connect_timeout_ms": 1500,
                             **login("operator", "wrong")}, "tool", "bad", token=False)
            # and there is no plain-TCP way in: the router listens on TLS only
            with pytest.raises(Exception):  # noqa: B017 - zenoh raises its own untyped error
                Node("mug", {"mode": "client", "connect": [endpoint.replace("tls/", "tcp/")],
                             "connect_timeout_ms": 1500, **login("operator")}, "tool", "plain", token=False)
        finally:
            for s in sessions:
                s.close()


def encode_model_bytes(model: WorldModel) -> bytes:
    from agm.runtime.protocol import encode_model
    return encode_model(model)


@pytest.mark.slow
def test_kill9_after_attribute_burst_keeps_every_republished_update(tmp_path):
    """Attribute updates are republished only after their batch is fsynced: whatever a
    subscriber saw survives kill -9 of the executive."""
    with Stack(tmp_path, "attrbot", mug({}, planners=0, planner_timeout=0.5)) as st:
        st.wait(lambda: st.model(timeout=0.5), 20, "the executive")
        seen = []
        st.subscribe(st.keys.model_attributes, lambda s: seen.append(decode_attributes(s.payload.to_bytes())))
        for i in range(2000):
            st.node.put(st.keys.attributes("pytest"), encode_attributes(AttributeUpdate("pytest", {1: {"n": str(i)}})))
        st.wait(lambda: len(seen) > 100, 10, "republished updates")
        old = st.pids()["executive"]
        os.kill(old, signal.SIGKILL)
        last_seen = int(seen[-1].symbols[1]["n"])
        st.wait(lambda: st.pids().get("executive") not in (None, old), 15, "the restart")
        m = st.wait(lambda: st.model(timeout=0.5), 20, "the restarted executive")
        assert int(m.symbols[1].attributes["n"]) >= last_seen
        assert m.version == 0


# A mission that is reachable in the relaxation (negation is ignored) but never
# true: detectObstacle can create obstacles without end, so the search runs on.
# A mug on a table the robot is not close to: the relaxation cannot see that a table is
# only ever made close by, so the search runs until its time limit (or bound).
ENDLESS = "{ 1:robot t:table m:mug m->t(in) 1->t(close)* }"


def _modelled_room(version: int) -> WorldModel:
    w = load_world(GRAMMARS / "mug-world.xml")
    w.symbols[2].type = "room"
    w.version = version
    return w


def test_plan_request_for_a_superseded_model_is_cancelled(tmp_path):
    with Stack(tmp_path, "cancelbot", mug(agents={})) as st:
        st.wait_up(timeout=20)                          # router, executive and planner
        # A request for the current model first: the planner may have missed its broadcast (it
        # can start after the executive), and it trusts a request only one version past the
        # newest it knows.  Then versions one and two past the current one.
        m = st.model()
        current = m.version
        first = decode_plan(st.wait_answer(st.keys.planner_plan, encode_plan_request(
            m, (GRAMMARS / "mug-mission.aggt").read_text()), what="the planner service's plan").payload)
        assert first.planner == "planner" and first.model_version == current, first
        result = {}

        def ask_old():
            t0 = time.monotonic()
            a = st.node.get_one(st.keys.planner_plan, encode_plan_request(_modelled_room(current + 1), ENDLESS,
                                                                            time_limit=60), timeout=90)
            result["answer"], result["seconds"] = a, time.monotonic() - t0

        t = threading.Thread(target=ask_old)
        t.start()
        # Kept: what is tested is a search cancelled while it runs, and the planner says
        # nothing when a search starts; 1 s lets the first request reach it and start.
        time.sleep(1.0)
        newer = st.node.get_one(st.keys.planner_plan, encode_plan_request(_modelled_room(current + 2), ENDLESS,
                                                                          time_limit=0.5), timeout=30)
        t.join(60)
        assert newer is not None and decode_plan(newer.payload).status == "timeout"
        old = decode_plan(result["answer"].payload)
        assert old.status == "cancelled" and old.model_version == current + 1
        assert result["seconds"] < 20  # not the 60 s time limit


def test_two_planner_services_answer_and_the_mission_completes(tmp_path):
    with Stack(tmp_path, "twoplanners", mug(delay=0.05, planners=2)) as st:
        st.wait_alive(("planner", "planner"), ("planner", "planner2"), timeout=20)
        plan = st.achieved(timeout=40)
        assert st.model().version == 14 and plan.steps == []
        # Both answer a plan request (for the current version, so neither cancels it).
        start = load_world(GRAMMARS / "mug-world.xml")
        start.version = 14
        answers = st.node.get(st.keys.planner_plan,
                              encode_plan_request(start, (GRAMMARS / "mug-mission.aggt").read_text()),
                              timeout=10, every_reply=True)
        plans = [decode_plan(a.payload) for a in answers if a.ok]
        assert {p.planner for p in plans} == {"planner", "planner2"}
        assert all(p.status == "solved" and len(p.steps) == 14 for p in plans), plans


def test_agent_refreshes_and_retries_after_a_stale_rejection(tmp_path):
    from agm.aggl import load_grammar
    from agm.rewrite import Engine
    from agm.runtime.agent import Agent, apply_step_to_model

    engine = Engine(load_grammar(GRAMMARS / "mug.aggl"))
    calls = []

    with Stack(tmp_path, "stalebot", mug(agents={})) as st:

        class Racer(Agent):
            def act(self, model, step):
                calls.append((step.rule, model.version))
                mine = apply_step_to_model(engine, model, step)
                if len(calls) == 1:
                    # Someone else gets the same step accepted first: ours turns stale.
                    r = decode_proposal_reply(st.ask(st.keys.proposal("rival"), encode_proposal(
                        Proposal("rival", model.version, mine))).payload)
                    assert r.accepted
                return mine

        agent = None
        try:
            st.wait(lambda: (p := st.plan()) is not None and p.steps, 20, "the first plan")
            agent = Racer("stalebot", "racer", ["modelYaw", "lookFirstWall"],
                          {"mode": "client", "connect": [st.endpoint]}).start()
            st.wait(lambda: (m := st.model()) is not None and m.version >= 2, 20, "the racer's retry")
            assert calls[:2] == [("modelYaw", 0), ("lookFirstWall", 1)]
            rejected = [e for e in st.events if e["event"] == "proposal_rejected"]
            assert rejected and rejected[0]["detail"]["code"] == "stale"
        finally:
            if agent is not None:
                agent.stop()


def test_ctrl_c_on_agm_up_stops_every_component_promptly(tmp_path):
    """Ctrl-C reaches the whole process group.  A signal may be delivered to any of a
    component's zenoh threads; every component must still stop by itself, before the
    launcher's 5 s grace runs out and it has to kill it."""
    with Stack(tmp_path, "ctrlc", mug()) as st:
        st.achieved(60)
        pids = st.pids()
        t = time.monotonic()
        st.proc.signal_group(signal.SIGINT)
        st.proc.wait(timeout=20)
        took = time.monotonic() - t
        log = st.dump_log()
        assert "did not stop" not in log, log
        assert "all components stopped" in log and took < 5.0, (took, log)
        for _name, pid in pids.items():
            with pytest.raises(ProcessLookupError):
                os.kill(pid, 0)
