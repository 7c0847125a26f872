"""Group commit over the wire (issue 10): many agents racing to propose on one model.  The
executive verifies each proposal on the model the ones before it will make, commits them in
batches (one fsync each) and answers after the fsync; whatever the batches, every accepted
proposal has its own version, in order, and is in the journal and the model."""

from __future__ import annotations

import threading
from collections import Counter
from pathlib import Path

import pytest
from harness import Stack, executive, planner

from agm.model import WorldModel
from agm.runtime.journal import Journal
from agm.worldio import world_to_json

pytest.importorskip("zenoh")

LAMPS = """name=lamps
===
types
{
\t(room)
\t(lamp)
\t(lit)
}
===
switchOn : active(1)
{
\t{
\t\tl:lamp(0,0)
\t}
\t=>
\t{
\t\tl:lit(0,0)
\t}
}

switchOff : active(1)
{
\t{
\t\tl:lit(0,0)
\t}
\t=>
\t{
\t\tl:lamp(0,0)
\t}
}
"""
ROOM, AGENTS, ROUNDS = 1000, 16, 6


def lamp_files(tmp: Path) -> tuple[Path, Path, Path]:
    w = WorldModel()
    w.add_symbol(ROOM, "room")
    for i in range(1, AGENTS + 1):
        w.add_symbol(i, "lamp", {"watts": "40"})
        w.add_link(i, ROOM, "in")
    paths = tmp / "lamps.aggl", tmp / "lamps-world.json", tmp / "lamps-mission.aggt"
    paths[0].write_text(LAMPS)
    paths[1].write_text(world_to_json(w))
    paths[2].write_text(f"{{ {ROOM}:room }}\n")
    return paths


def test_agents_racing_on_one_model_each_get_their_own_version_and_nothing_acknowledged_is_lost(tmp_path):
    g, world, mission = lamp_files(tmp_path)
    replies: list[tuple[int, int, str, int]] = []      # (agent's lamp, base, code, version)
    lock = threading.Lock()
    with Stack(tmp_path, "lampbot", [executive(g, world, mission, snapshot_every=7), planner(g)]) as st:
        st.wait(lambda: st.plan(timeout=0.5), 30, "the first plan")
        start = threading.Barrier(AGENTS)

        def agent(lamp: int) -> None:
            start.wait()
            for _ in range(ROUNDS):
                model = st.wait(lambda: st.model(), 20, "the model")
                mine = model.copy()
                mine.symbols[lamp].type = "lit" if mine.symbols[lamp].type == "lamp" else "lamp"
                r = st.propose(mine, model.version, agent=f"a{lamp}")
                with lock:
                    replies.append((lamp, model.version, r.code, r.version))

        threads = [threading.Thread(target=agent, args=(i,)) for i in range(1, AGENTS + 1)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=120)
        assert len(replies) == AGENTS * ROUNDS
        codes = Counter(code for _, _, code, _ in replies)
        assert set(codes) <= {"accepted", "stale"}, codes
        accepted = sorted(v for _, _, code, v in replies if code == "accepted")
        assert accepted == list(range(1, len(accepted) + 1))     # each its own version, none skipped
        final = st.wait(lambda: st.model(), 20, "the model")
        assert final.version == len(accepted)
        switches = Counter(lamp for lamp, _, code, _ in replies if code == "accepted")
        assert all(final.symbols[i].type == ("lit" if switches[i] % 2 else "lamp") for i in range(1, AGENTS + 1))
        events = st.wait(lambda: sorted(e["version"] for e in st.events if e["event"] == "proposal_accepted")
                         if sum(e["event"] == "proposal_accepted" for e in st.events) == len(accepted) else None,
                         10, "an accepted event per accepted proposal")
        assert events == accepted                                 # each event names the version it made
    rec = Journal(tmp_path / "state" / "executive").recover()    # every acknowledged change, after the stop
    assert rec is not None and WorldModel.from_dict(rec["model"]).to_dict() == final.to_dict()
