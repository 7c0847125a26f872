"""The paper's experiment end to end: `agm demo` starts the real stack (router,
executive, planner, the SAPIEN sim, perception, the four agents) over Zenoh on
loopback, gives the mission, and checks the final model against the room as
built.  Each run takes well under a minute; the sim moves 4x faster than real
time here (the 20-seed numbers in docs/demo.md are at real time)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAPER_PLAN = ["modelYaw", "lookFirstWall", "modelWall", "lookNextWall", "modelWall", "lookNextWall", "modelWall",
              "lookNextWall", "modelLastWall", "detectObstacle", "approachObstacle", "modelTable",
              "detectObjectInTable", "modelMugInTable"]

pytestmark = pytest.mark.slow


def demo(*args: str, timeout: float = 240) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.run([sys.executable, "-m", "agm.cli", "demo", "--json", "--speed", "4", *args], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=timeout)
    assert p.returncode in (0, 1), p.stderr[-3000:]
    rep = json.loads(p.stdout)
    if not rep["success"]:
        log = Path(rep["log"]).read_text()[-6000:] if Path(rep["log"]).exists() else ""
        pytest.fail(f"demo failed: {json.dumps({k: v for k, v in rep.items() if k != 'events'})}\n"
                    f"events: {rep['events']}\nlog tail:\n{log}")
    return rep


def accepted(rep: dict) -> list[str]:
    return [e["event"] for e in rep["events"] if e["source"] not in ("executive", "planner")
            and not e["event"].startswith(("plan", "rejected"))]


def test_the_papers_experiment_reaches_the_mission_and_models_the_room():
    rep = demo("--seed", "1")
    assert rep["plan"] == PAPER_PLAN              # the first plan: the paper's 14 steps
    done = accepted(rep)
    for rule in set(PAPER_PLAN):
        assert rule in done, (rule, done)
    assert rep["mission_seconds"] > 0 and rep["final_version"] >= 14
    for k, v in rep["errors"].items():
        assert v is not None and v <= rep["tolerances_cm"][k], (k, v)
    # Table 11: every accepted change came from the agent that implements its rule.
    by = {e["event"]: e["source"] for e in rep["events"]}
    assert by["modelYaw"] == "yaw" and by["approachObstacle"] == "saccade"
    assert by["modelLastWall"] == "distance" and by["modelMugInTable"] == "unknown"


def test_replans_when_the_obstacle_approached_is_a_chair():
    rep = demo("--seed", "2", "--nearest", "chair", "--set", "unknown.prefer_tops=false")
    done = accepted(rep)
    assert "modelNotTable" in done
    # After the refutation the robot looked for another obstacle and found the table.
    i = done.index("modelNotTable")
    assert "detectObstacle" in done[i:] and "modelTable" in done[i:]
    plans = [e for e in rep["events"] if e["event"].startswith("plan:")]
    assert len(plans) > len(done) // 2


def test_replans_when_the_first_table_holds_no_mug():
    rep = demo("--seed", "3", "--mug-on", "far")
    done = accepted(rep)
    assert "modelNotMug" in done and "modelTableWithoutMug" in done
    assert done.count("modelTable") == 2 and done[-1] == "modelMugInTable"
