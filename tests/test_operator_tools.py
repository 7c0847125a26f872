"""Operator tools fail fast and say why (issue 10): no stack up is exit 7 within seconds,
Ctrl-C is exit 130 without a traceback, and --json errors are JSON.  Real processes."""

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from harness import agm_cmd, clean_env, free_port

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("command", [["status"], ["model"], ["watch", "--count", "1"], ["plan-show"]])
def test_a_tool_with_no_stack_up_fails_within_seconds_naming_the_endpoint(command):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = {**clean_env(), "AGM_CONNECT_TIMEOUT": "1.5"}
    r = subprocess.run(agm_cmd(*command, "--robot", "nobody", "--connect", endpoint), capture_output=True,
                       text=True, env=env, timeout=30, cwd=ROOT)
    assert r.returncode == 7, (r.returncode, r.stderr)
    assert f"no Zenoh router answered at {endpoint}" in r.stderr and "Traceback" not in r.stderr


def test_json_errors_are_json():
    r = subprocess.run(agm_cmd("status", "--robot", "nobody", "--connect", f"tcp/127.0.0.1:{free_port()}",
                               "--json"), capture_output=True, text=True, timeout=30, cwd=ROOT,
                       env={**clean_env(), "AGM_CONNECT_TIMEOUT": "1"})
    out = json.loads(r.stdout)
    assert out["exit"] == 7 == r.returncode and "no Zenoh router" in out["error"]
    r = subprocess.run(agm_cmd("plan", str(ROOT / "grammars" / "mug.aggl"), str(ROOT / "grammars" / "mug-world.xml"),
                               str(ROOT / "no-such-mission.aggt"), "--json"),
                       capture_output=True, text=True, timeout=30, cwd=ROOT, env=clean_env())
    out = json.loads(r.stdout)
    assert r.returncode == 2 == out["exit"] and "no-such-mission.aggt" in out["error"]


def test_ctrl_c_in_a_long_plan_is_exit_130_without_a_traceback(tmp_path):
    world = tmp_path / "room.xml"            # the paper's room, modelled
    world.write_text((ROOT / "grammars" / "mug-world.xml").read_text().replace('type="floor"', 'type="room"'))
    mission = tmp_path / "endless.aggt"      # a mug on a table the robot is not close to: minutes of search
    mission.write_text("{ 1:robot t:table m:mug m->t(in) 1->t(close)* }")
    p = subprocess.Popen(agm_cmd("plan", str(ROOT / "grammars" / "mug.aggl"), str(world), str(mission)),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=clean_env())
    time.sleep(3)       # kept: the search must be under way when the interrupt comes
    assert p.poll() is None, p.communicate()
    os.kill(p.pid, signal.SIGINT)
    out, err = p.communicate(timeout=30)
    assert p.returncode == 130 and "interrupted" in err and "Traceback" not in err, err


def test_a_second_agm_up_on_the_same_settings_is_refused_and_the_first_keeps_running(tmp_path):
    """It used to start a second executive on the same journal and robot, and on exit
    delete launcher.json, so the first stack's `agm status` showed `pid None`."""
    from harness import Stack, executive, planner
    with Stack(tmp_path, "lockbot", [executive(), planner()]) as st:
        st.wait_up(timeout=60)
        before = st.launcher_state()
        second = subprocess.run(agm_cmd("up", st.settings), capture_output=True, text=True, env=st.env,
                                timeout=60, cwd=ROOT)
        assert second.returncode == 2, second.stderr
        assert "another `agm up` runs on these settings" in second.stderr and str(before["launcher_pid"]) in \
            second.stderr
        assert st.launcher_state() == before                  # the first stack's pid file is untouched
        assert st.model().version == 0                         # and its executive still answers


def test_a_settings_file_is_checked_before_anything_starts(tmp_path):
    """A typo'd key used to be ignored; a missing file was exit 70 with a traceback."""
    r = subprocess.run(agm_cmd("up", tmp_path / "missing.toml"), capture_output=True, text=True, timeout=30,
                       cwd=ROOT, env=clean_env())
    assert r.returncode == 2 and "cannot read settings" in r.stderr and "Traceback" not in r.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text('robot = "x"\n[zenoh]\nendpiont = "tcp/127.0.0.1:1"\n')
    r = subprocess.run(agm_cmd("up", bad), capture_output=True, text=True, timeout=30, cwd=ROOT, env=clean_env())
    assert r.returncode == 2 and f"{bad}:3: unknown key 'endpiont' (did you mean 'endpoint'?)" in r.stderr
    bad.write_text('robot = "x"\n[[component]]\nname = "p"\nrole = "planner"\nplanner_timeout = "soon"\n')
    r = subprocess.run(agm_cmd("up", bad), capture_output=True, text=True, timeout=30, cwd=ROOT, env=clean_env())
    assert r.returncode == 2 and f"{bad}:5: planner_timeout must be int or float, got 'soon'" in r.stderr
    assert not (tmp_path / "state").exists()                # nothing started


def test_every_component_setting_a_service_reads_is_one_the_settings_check_knows():
    # a key read with comp.get("...") but not declared would be refused as unknown in a settings file
    import re

    from agm.runtime.settings import COMPONENT_KEYS
    read = set()
    for path in [*(ROOT / "services").rglob("*.py"), *(ROOT / "agm" / "runtime").glob("*.py")]:
        read |= set(re.findall(r'\bcomp(?:onent)?(?:\.get\(|\[)"([a-z_]+)"', path.read_text(encoding="utf-8")))
    assert {"proposals_batch", "local_verify", "attributes_batch"} <= read     # (the scan finds them)
    assert sorted(read - set(COMPONENT_KEYS)) == []


def test_agm_ls_lists_the_robots_and_their_live_components(tmp_path):
    from harness import Stack, executive, planner
    with Stack(tmp_path, "lsbot", [executive(), planner()]) as st:
        st.wait_up(timeout=60)
        r = subprocess.run(agm_cmd("ls", "--connect", st.endpoint, "--json"), capture_output=True, text=True,
                           timeout=30, cwd=ROOT, env=clean_env())
        assert r.returncode == 0, r.stderr
        found = json.loads(r.stdout)
        assert {(c["role"], c["name"]) for c in found["lsbot"]} >= {("executive", "executive"),
                                                                    ("planner", "planner"), ("router", "router")}
        text = subprocess.run(agm_cmd("ls", "--connect", st.endpoint), capture_output=True, text=True,
                              timeout=30, cwd=ROOT, env=clean_env()).stdout
        assert text.startswith("lsbot\n") and "executive" in text


def test_agm_watch_prints_one_readable_line_per_event():
    from agm.runtime.tools import format_event
    steps = [{"rule": f"r{i}", "params": {"a": i}} for i in range(9)]
    line = format_event({"time": 0, "version": 3, "source": "executive", "event": "plan",
                         "detail": {"status": "solved", "steps": steps, "cost": 9.0, "planner": "planner",
                                    "seconds": 0.012, "rules": [s["rule"] for s in steps]}})
    assert "v3 executive: plan: 9 steps, cost 9 (solved, planner, 12 ms): r0, r1, r2, r3, r4, r5, ... (3 more)" in line
    assert "params" not in line and "\n" not in line
    line = format_event({"time": 0, "version": 4, "source": "executive", "event": "proposal_rejected",
                         "detail": {"agent": "yaw", "code": "stale", "reason": "stale: based on v2"}})
    assert line.endswith("v4 executive: rejected from yaw (stale): stale: based on v2")
    line = format_event({"time": 0, "version": 1, "source": "executive", "event": "mission_changed",
                         "detail": {"text": "x" * 500}})
    assert len(line) < 140 and line.endswith("...")
