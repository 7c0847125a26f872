"""The executive's journal keeps what changed, not the whole state (issue 10: every record held
the whole model and mission, so a 1 MB mission was fsynced per proposal, and the state directory
grew without bound).  Real executive core, real verifier, real journal on disk."""

from __future__ import annotations

import functools
from pathlib import Path

import pytest
from conftest import grammar

from agm.model import WorldModel
from agm.planner import plan
from agm.problem import load_problem
from agm.rewrite import Engine, apply_to_model
from agm.runtime.journal import Journal, JournalError, model_change
from agm.runtime.protocol import ACCEPTED, AttributeUpdate, Proposal
from agm.verify import Verifier
from agm_services.executive.core import ExecutiveCore, verify_here

ROOT = Path(__file__).resolve().parent.parent
GRAMMAR, WORLD, MISSION = (ROOT / "grammars" / n for n in ("mug.aggl", "mug-world.xml", "mug-mission.aggt"))

LAMPS = grammar("""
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
""", "(room)\n(lamp)\n(lit)")


def verifier(g):
    return functools.partial(verify_here, Verifier(g))


def lamps_world(n: int = 8) -> WorldModel:
    w = WorldModel()
    w.add_symbol(100, "room")
    for i in range(1, n + 1):
        w.add_symbol(i, "lamp", {"watts": "40"})
        w.add_link(i, 100, "in")
    return w


def switched(model: WorldModel, lamp: int) -> WorldModel:
    m = model.copy()
    m.symbols[lamp].type = "lit" if m.symbols[lamp].type == "lamp" else "lamp"
    return m


def test_a_proposal_record_holds_its_change_not_the_model_and_mission(tmp_path):
    """A 1 MB mission is written once (and in snapshots), not fsynced with every proposal."""
    p = load_problem(GRAMMAR, WORLD, MISSION)
    mission = "# " + "x" * 1_000_000 + "\n" + MISSION.read_text()
    verify = verifier(p.grammar)
    core = ExecutiveCore(p.grammar, p.world, mission, Journal(tmp_path, snapshot_every=100), verify)
    journal = tmp_path / "journal.jsonl"
    sizes = [journal.stat().st_size]
    engine = Engine(p.grammar)
    for step in plan(p.grammar, p.world, p.mission).steps:          # the whole mission, 14 proposals
        assert core.propose(Proposal("a", core.version, apply_to_model(engine, core.model, step))).reply.accepted
        sizes.append(journal.stat().st_size)
    grown = [b - a for a, b in zip(sizes, sizes[1:])]
    assert sizes[0] > 1_000_000 and max(grown) < 3_000, grown        # the init record, then only changes
    core.journal.close()
    again = ExecutiveCore(p.grammar, p.world, "", Journal(tmp_path), verify)
    assert again.model.to_dict() == core.model.to_dict() and again.version == 14
    assert again.mission_text == mission


def test_replaying_changes_rebuilds_every_kind_of_change_exactly(tmp_path):
    """model_change and the journal's replay: symbols added, removed and retyped, links added
    and removed, attributes changed, the version."""
    old = lamps_world(4)
    new = old.copy()
    new.remove_symbol(4)                              # with its link
    new.symbols[1].type = "lit"
    new.symbols[2].attributes = {"watts": "60"}
    new.add_symbol(9, "lamp", {"new": "yes"})
    new.add_link(9, 100, "in", {"seen": "1"})
    new.remove_link(3, 100, "in")
    new.add_link(1, 2, "next")
    new.links[(2, 100, "in")].attributes["dist"] = "2"
    new.version = 7
    change = model_change(old, new)
    assert change["removed"] == [4] and change["unlinked"] == [[3, 100, "in"], [4, 100, "in"]]
    assert {s["id"] for s in change["symbols"]} == {1, 2, 9}                  # only what changed
    j = Journal(tmp_path)
    j.append("init", {"model": old.to_dict(), "mission": "m"})
    j.append("proposal", {"change": change})
    j.close()
    assert Journal(tmp_path).recover()["model"] == new.to_dict()
    # a change that does not fit the state before it is damage, named, not guessed around
    j = Journal(tmp_path / "bad")
    j.append("init", {"model": old.to_dict(), "mission": "m"})
    j.append("proposal", {"change": {**change, "removed": [42]}})
    j.close()
    with pytest.raises(JournalError, match=r"journal.jsonl:2: the change does not apply to the state before it"):
        Journal(tmp_path / "bad").recover()


def test_disk_use_stays_bounded_and_a_restart_resumes_with_every_acknowledged_change(tmp_path):
    """Snapshots rotate the journal and only keep_segments closed segments stay: the state
    directory holds a bounded number of files and bytes however long the executive runs."""
    verify = verifier(LAMPS)
    core = ExecutiveCore(LAMPS, lamps_world(), "{ 100:room }", Journal(tmp_path, snapshot_every=5, keep_segments=2),
                         verify, checkpoint_every=50)
    peak_files = peak_bytes = 0
    for i in range(120):
        assert core.propose(Proposal("a", core.version, switched(core.model, 1 + i % 8))).reply.code == ACCEPTED
        for k in range(10):
            core.update_attributes(AttributeUpdate("b", {1 + k % 8: {"seen": f"{i}.{k}"}}))
        core.sync()
        if i % 30 == 29:
            ok, _ = core.set_mission(f"# mission {i}\n{{ 100:room }}")
            assert ok
        files = [f for f in tmp_path.iterdir() if f.name != "journal.lock"]
        peak_files = max(peak_files, len(files))
        peak_bytes = max(peak_bytes, sum(f.stat().st_size for f in files))
    assert peak_files <= 4, sorted(f.name for f in tmp_path.iterdir())   # snapshot, journal, 2 segments
    assert peak_bytes < 40_000, peak_bytes                                 # 120 proposals + 1,200 updates later
    core.journal.close()
    again = ExecutiveCore(LAMPS, lamps_world(), "", Journal(tmp_path), verify)
    assert again.model.to_dict() == core.model.to_dict() and again.version == 120
    assert again.mission_text == core.mission_text == "# mission 119\n{ 100:room }"


def test_a_torn_change_record_is_dropped_and_a_journal_of_whole_records_still_resumes(tmp_path):
    verify = verifier(LAMPS)
    core = ExecutiveCore(LAMPS, lamps_world(), "{ 100:room }", Journal(tmp_path), verify)
    for _ in range(3):
        assert core.propose(Proposal("a", core.version, switched(core.model, 1))).reply.accepted
    core.journal.close()
    with open(tmp_path / "journal.jsonl", "ab") as f:
        f.write(b'{"seq":5,"time":1,"kind":"proposal","change":{"ver')     # a crash mid-write
    again = ExecutiveCore(LAMPS, lamps_world(), "", Journal(tmp_path), verify)
    assert again.version == 3 and again.model.to_dict() == core.model.to_dict()
    again.journal.close()
    # the journals written before records held changes: every record the whole state
    old = tmp_path / "old"
    j = Journal(old)
    for v in range(3):
        w = lamps_world()
        w.version = v
        j.append("proposal" if v else "init", {"model": w.to_dict(), "mission": "{ 100:room }"})
    j.close()
    assert ExecutiveCore(LAMPS, lamps_world(), "", Journal(old), verify).version == 2


WRITE_FAILS = r'''
import json, resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)      # a write past the limit fails instead of killing us
from agm.runtime.journal import Journal

j = Journal(sys.argv[1])
j.append("init", {"model": {"version": 0, "symbols": [], "links": []}, "mission": "m0"})
path = j.journal_path
durable = path.stat().st_size
j.write("mission", {"mission": "one"})            # a batch: written, not yet synced
j.write("mission", {"mission": "two"})
out = {"written": path.stat().st_size > durable, "pending": j.pending}
_, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
resource.setrlimit(resource.RLIMIT_FSIZE, (path.stat().st_size + 10, hard))     # the disk is full
try:
    j.write("mission", {"mission": "x" * 100})
    out["third"] = "written"
except OSError as e:
    out["third"] = e.strerror
out["cut_to_durable"] = path.stat().st_size == durable
out["after"] = [j.pending, j.seq, j.recover()["mission"]]
resource.setrlimit(resource.RLIMIT_FSIZE, (hard, hard))                          # space is back
j.write("mission", {"mission": "three"})
j.sync()
j.close()
rec = Journal(sys.argv[1]).recover()
out["restarted"] = [rec["seq"], rec["mission"]]
print(json.dumps(out))
'''


def test_a_failed_write_cuts_the_journal_back_to_its_last_durable_record_not_its_last_written(tmp_path):
    """Group commit writes a batch of records before one fsync; a write that fails (a full
    disk: RLIMIT_FSIZE in a child) must take the unsynced records before it with it, none
    of which was acknowledged, so that the core reloads exactly the durable state."""
    import json
    import subprocess
    import sys
    r = subprocess.run([sys.executable, "-c", WRITE_FAILS, str(tmp_path / "state")], capture_output=True, text=True,
                       cwd=ROOT, timeout=60)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["written"] and out["pending"] == 2
    assert out["third"] == "File too large" and out["cut_to_durable"]
    assert out["after"] == [0, 1, "m0"]                   # seq and state as last durable
    assert out["restarted"] == [2, "three"]


def test_records_written_in_a_batch_are_durable_with_one_fsync_and_snapshot_on_schedule(tmp_path, monkeypatch):
    """``write`` defers the fsync to ``sync``; a due snapshot is taken at the durable point."""
    import os
    fsyncs: list[int] = []
    real = os.fsync
    j = Journal(tmp_path, snapshot_every=4)
    j.append("init", {"model": lamps_world(2).to_dict(), "mission": "m"})
    monkeypatch.setattr(os, "fsync", lambda fd: (fsyncs.append(fd), real(fd))[1])
    for i in range(3):
        j.write("mission", {"mission": f"m{i}"})
    assert fsyncs == [] and j.pending == 3
    j.sync(full=lambda: {"model": lamps_world(2).to_dict(), "mission": "m2"})
    assert len(fsyncs) >= 1 and j.pending == 0 and (tmp_path / "snapshot.json").exists()   # 4 records: due
    n = len(fsyncs)
    j.sync()
    assert len(fsyncs) == n                                # nothing written since: no fsync
    j.close()
    rec = Journal(tmp_path).recover()
    assert rec["seq"] == 4 and rec["mission"] == "m2"
