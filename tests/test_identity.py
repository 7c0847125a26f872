"""Who is who on the wire: an agent proposes and sends attribute updates on keys that end
in its own name (``proposal/<agent>``, ``attributes/<agent>``), and the executive takes
the name from the key.  In the secure profile the router's ACL binds each of those keys,
the agent's rule declaration (``agent/<agent>``) and its liveliness token to its login, so
an agent can act only as itself.  Real processes over real Zenoh (tests/harness.py)."""

from __future__ import annotations

import pytest
from harness import ROOT, Stack, free_port, sync

from agm.runtime.protocol import (
    AttributeUpdate,
    Proposal,
    decode_agent_info,
    decode_attributes,
    decode_proposal_reply,
    encode_agent_info,
    encode_attributes,
    encode_proposal,
)

zenoh = pytest.importorskip("zenoh")
from agm.runtime.node import Node

RULES = {"navigator": ["approachObstacle", "modelYaw"],
         "walls": ["lookFirstWall", "lookNextWall", "modelLastWall", "modelWall"],
         "objects": ["detectObjectInTable", "detectObstacle", "modelMugInTable", "modelTable"]}


def _wrong(model):
    bad = model.copy()
    bad.symbols[1].type = "table"      # no rule retypes the robot: invalid, so nothing changes
    return bad


# -- both profiles: the key names the agent -----------------------------------------------------

def test_the_executive_takes_the_agents_name_from_the_key(tmp_path):
    from harness import executive
    with Stack(tmp_path, "keybot", [executive(planner_timeout=0.5)]) as st:
        m = st.wait(lambda: st.model(), 20, "the executive's model")
        # the payload may not name another agent than its key ...
        r = decode_proposal_reply(st.ask(st.keys.proposal("alice"),
                                         encode_proposal(Proposal("bob", m.version, _wrong(m)))).payload)
        assert r.code == "malformed" and "'bob' is not the agent its key names ('alice')" in r.reason, r
        # ... and the key's agent is the one the executive's events name
        r = st.propose(_wrong(m), m.version, agent="alice")
        assert r.code == "invalid"
        ev = st.wait(lambda: [e for e in st.events if e["event"] == "proposal_rejected"
                              and e["detail"]["code"] == "invalid"], 5, "the rejection event")
        assert ev[0]["detail"]["agent"] == "alice"
        # a wildcard names no agent: an error reply, not a proposal
        a = st.ask("agm/keybot/proposal/*", encode_proposal(Proposal("alice", m.version, m)))
        assert not a.ok and b"does not end in one agent's name" in a.payload
        # an attribute update is the key's agent's: republished under that name
        seen = []
        st.subscribe(st.keys.model_attributes, lambda s: seen.append(decode_attributes(s.payload.to_bytes())))
        st.node.put(st.keys.attributes("alice"), encode_attributes(AttributeUpdate("bob", {1: {"x": "1"}})))
        st.node.put(st.keys.attributes("alice"), encode_attributes(AttributeUpdate("alice", {1: {"x": "2"}})))
        st.wait(lambda: seen, 5, "the republished update")
        assert [(u.agent, u.symbols) for u in seen] == [("alice", {1: {"x": "2"}})]
        assert st.wait(lambda: [e for e in st.events if e["event"] == "attributes_rejected"], 5,
                       "the rejected update")[0]["detail"]["reason"].startswith("attributes.agent")


# -- the secure profile: two agent users, each only itself ----------------------------------------

@pytest.fixture(scope="module")
def secure(tmp_path_factory):
    pytest.importorskip("cryptography")
    from agm.runtime.secrets import make_secrets
    tmp = tmp_path_factory.mktemp("identity")
    secrets = tmp / "secrets"
    pw = make_secrets(secrets, ["executive", "planner", "navigator", "walls", "objects", "operator"])
    endpoint = f"tls/localhost:{free_port()}"

    def login(user: str) -> dict:
        return {"tls_root_ca": str(secrets / "ca.pem"), "user": user, "password": pw[user]}

    with Stack(tmp, "mug", settings=ROOT / "configs" / "mug-secure.toml", endpoint=endpoint,
               env={"AGM_SECRETS_DIR": str(secrets)}, security=login("operator")) as st:
        st.achieved(timeout=40)
        sessions = {u: Node("mug", {"mode": "client", "connect": [endpoint], **login(u)}, "tool", f"as-{u}",
                            token=False) for u in ("walls", "objects")}
        try:
            yield st, sessions
        finally:
            for s in sessions.values():
                s.close()


PAIRS = [("walls", "objects"), ("objects", "walls")]


@pytest.mark.slow
@pytest.mark.parametrize("me,other", PAIRS)
def test_an_agent_cannot_propose_as_another(secure, me, other):
    st, sessions = secure
    node, m = sessions[me], st.model()
    forged = encode_proposal(Proposal(other, m.version, _wrong(m)))
    # on the other's key: the router drops the query, so nothing answers
    assert node.get(st.keys.proposal(other), forged, timeout=1.0) == []
    # nor on a wildcard that would reach it
    assert node.get("agm/mug/proposal/*", forged, timeout=1.0) == []
    # on its own key, with the other's name in the payload: refused
    r = decode_proposal_reply(node.get_one(st.keys.proposal(me), forged, timeout=5.0).payload)
    assert r.code == "malformed" and f"{other!r} is not the agent its key names" in r.reason
    # as itself it is heard, and named
    n = len(st.events)
    r = decode_proposal_reply(node.get_one(st.keys.proposal(me), encode_proposal(
        Proposal(me, m.version, _wrong(m))), timeout=5.0).payload)
    assert r.code == "invalid"
    ev = st.wait(lambda: [e for e in st.events[n:] if e["event"] == "proposal_rejected"], 5, "the event")
    assert ev[0]["detail"]["agent"] == me and st.model().version == m.version


@pytest.mark.slow
@pytest.mark.parametrize("me,other", PAIRS)
def test_an_agent_cannot_send_attribute_updates_as_another(secure, me, other):
    st, sessions = secure
    node, seen = sessions[me], []
    st.subscribe(st.keys.model_attributes, lambda s: seen.append(decode_attributes(s.payload.to_bytes())))
    node.put(st.keys.attributes(other), encode_attributes(AttributeUpdate(other, {1: {"forged_by": me}})))
    node.put(st.keys.attributes(me), encode_attributes(AttributeUpdate(me, {1: {"sent_by": me}})))
    # the same session's puts arrive in order: once its own is republished, the forged one had its chance
    st.wait(lambda: any(u.symbols.get(1, {}).get("sent_by") == me for u in seen), 5, "its own update")
    assert all(u.agent != other for u in seen), [u.to_dict() for u in seen]
    assert "forged_by" not in st.model().symbols[1].attributes


@pytest.mark.slow
def test_an_agent_cannot_fake_liveliness_for_another_role_or_agent(secure):
    st, sessions = secure
    node = sessions["walls"]
    fakes = ["agm/mug/alive/executive/impostor", "agm/mug/alive/planner/impostor",
             "agm/mug/alive/agent/impostor", "agm/mug/alive/router/impostor"]
    for key in fakes:
        try:
            node.keep(node.session.liveliness().declare_token(key))
        except zenoh.ZError:
            pass                          # refused outright is as good as dropped
    sync(node)                            # the router has seen the declarations
    alive = st.alive()
    assert not set(fakes) & set(alive), alive
    assert "agm/mug/alive/agent/walls" in alive     # the real one's own token still counts


@pytest.mark.slow
def test_an_agent_cannot_answer_for_another_agents_rules(secure):
    st, sessions = secure
    node = sessions["walls"]
    claim = encode_agent_info("objects", ["modelYaw"])
    for key in (st.keys.agent_info("objects"), "agm/mug/agent/*"):
        try:
            node.queryable(key, lambda q, key=key: node.reply(q, st.keys.agent_info("objects"), claim))
        except zenoh.ZError:
            pass
    sync(node)
    answers = st.node.get(st.keys.agent_info("objects"), timeout=2.0, every_reply=True)
    assert [decode_agent_info(a.payload)["rules"] for a in answers] == [RULES["objects"]]
