"""``docker compose up``, for real: compose.yaml's stack, one container a component, runs the
paper's experiment.

It needs a Docker engine and a compose (``docker compose`` or Debian's ``docker-compose``); where
none answers the tests skip and say why (CI's .ci/run starts one with tools/docker-engine.sh).
The image comes from tools/docker-build.sh, whose base image, wheelhouse and layers are cached
on the machine, so only the first run pays for them (about 5 minutes; later ones seconds).

1. ``up`` reaches "mission achieved", and the model passes the checks of ``agm demo`` (four walls,
   a mug on a table, the geometry within tolerance against the sim's ground truth); every container
   turns healthy; the live view answers on 127.0.0.1 and the router is on no host port.
2. A second run, in which the processes of the executive, the planner and the unknown agent are
   killed (SIGKILL, as a crash or the OOM killer would: the restart policy brings them back), the
   saccade agent's container is stopped with ``docker kill`` (an operator's stop, which Docker never
   undoes: ``docker compose start`` does), and the planner and the unknown agent are cut off the
   network for a few seconds: the mission still completes with the same checks, every version is
   acknowledged once and in order (none lost, none given twice), the restarted executive resumes
   at the last version it acknowledged, and the versions only grow.

Each run is its own compose project (containers, network, journal volume), removed at the end.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time
import urllib.request
from pathlib import Path

import pytest
from harness import ROOT, Proc, free_port, wait_for

pytestmark = [pytest.mark.docker, pytest.mark.timeout(1200)]

CONFIG = "configs/mug-sim.toml"      # inside the containers: /app/configs, the checkout's (compose.yaml)
IMAGE = os.environ.get("AGM_IMAGE", "agm:latest")
COMPONENTS = ["router", "executive", "planner", "sim", "perception", "yaw", "saccade", "distance", "unknown",
              "webview"]


def _run(cmd: list[str], timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)


def _engine_problem() -> str | None:
    """Why no container can run here, or None."""
    if shutil.which("docker") is None:
        return "no docker command (apt-get install docker.io docker-compose; tools/docker-engine.sh start)"
    try:
        r = _run(["docker", "info", "--format", "{{.ServerVersion}}"], timeout=30)
    except subprocess.TimeoutExpired:
        return "docker info did not answer within 30 s"
    if r.returncode != 0:
        return f"no Docker engine answers: {(r.stderr.strip().splitlines() or ['?'])[-1]}"
    return None


def _compose_command() -> list[str] | None:
    if _run(["docker", "compose", "version"]).returncode == 0:
        return ["docker", "compose"]
    return ["docker-compose"] if shutil.which("docker-compose") else None


@pytest.fixture(scope="module")
def compose_cmd() -> list[str]:
    """The compose command, once the image is built (tools/docker-build.sh, cached)."""
    why = _engine_problem()
    if why is None and (cmd := _compose_command()) is None:
        why = "neither `docker compose` nor `docker-compose` is installed"
    if why is not None:
        print(f"\ntest_compose: SKIPPED, Docker cannot run here: {why}")
        pytest.skip(f"Docker cannot run here: {why}")
    r = _run([str(ROOT / "tools" / "docker-build.sh")], timeout=1200, cwd=ROOT, env={**os.environ, "AGM_IMAGE": IMAGE})
    assert r.returncode == 0, f"tools/docker-build.sh failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return cmd


class Project:
    """One compose project of compose.yaml (its own containers, network and journal volume), its
    tool containers (``tool``: an ``agm`` command on the project's network), and on ``close()``
    every container's log saved beside the test, then all of it removed."""

    def __init__(self, compose_cmd: list[str], name: str, workdir: Path):
        self.name, self.workdir = name, workdir
        self.web_port = free_port()
        self.env = {**os.environ, "AGM_WEBVIEW_PORT": str(self.web_port), "AGM_IMAGE": IMAGE}
        self.base = [*compose_cmd, "-p", name, "-f", str(ROOT / "compose.yaml")]
        self.tools: list[tuple[str, Proc]] = []
        self._ids: dict[str, str] = {}

    def compose(self, *args: str, timeout: float = 300) -> subprocess.CompletedProcess:
        r = _run([*self.base, *args], timeout=timeout, cwd=ROOT, env=self.env)
        assert r.returncode == 0, f"compose {' '.join(args)} failed:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}"
        return r

    def up(self) -> None:
        self.compose("up", "-d", "--no-build")

    def container(self, service: str) -> str:
        """The service's container id (the same across restarts and `start`)."""
        if service not in self._ids:
            cid = self.compose("ps", "-q", service).stdout.strip()
            assert cid, f"no container for {service}"
            self._ids[service] = cid
        return self._ids[service]

    def inspect(self, service: str, fmt: str) -> str:
        r = _run(["docker", "inspect", "-f", fmt, self.container(service)])
        assert r.returncode == 0, r.stderr
        return r.stdout.strip()

    def tool(self, name: str, *args: str, volume: str | None = None) -> Proc:
        """``args`` in a container of the image on the project's network (the router's only way in)."""
        cname = f"{self.name}-{name}"
        cmd = ["docker", "run", "--rm", "--name", cname, "--network", f"{self.name}_agm",
               "-e", "AGM_ZENOH_ENDPOINT=tcp/router:7447",
               "-v", f"{ROOT / 'configs'}:/app/configs:ro", "-v", f"{ROOT / 'grammars'}:/app/grammars:ro"]
        if volume:
            cmd += ["-v", volume]
        p = Proc([*cmd, IMAGE, *args], self.workdir / f"{name}.out", env=self.env, err=self.workdir / f"{name}.err")
        self.tools.append((cname, p))
        return p

    def tool_output(self, name: str, *args: str, timeout: float, volume: str | None = None) -> str:
        p = self.tool(name, *args, volume=volume)
        rc = p.wait(timeout)
        assert rc == 0, f"{' '.join(args)} exited {rc}:\n{p.errors()[-3000:]}\n{p.tail(3000)}"
        return p.output()

    def close(self) -> None:
        for cname, p in self.tools:
            _run(["docker", "rm", "-f", cname])
            p.stop()
        try:
            logs = _run([*self.base, "logs", "--no-color", "--timestamps"], timeout=120, cwd=ROOT, env=self.env)
            (self.workdir / "compose.log").write_text(logs.stdout + logs.stderr)
        finally:
            _run([*self.base, "down", "-v", "--remove-orphans", "--timeout", "5"], timeout=300, cwd=ROOT,
                 env=self.env)

    def log_tail(self, n: int = 4000) -> str:
        p = self.workdir / "compose.log"
        return p.read_text()[-n:] if p.exists() else ""


@pytest.fixture
def project(compose_cmd, tmp_path):
    """``project(tag)``: a new Project; at teardown its containers' logs are saved and printed
    (pytest shows a test's teardown output only when it failed)."""
    projects: list[Project] = []

    def make(tag: str) -> Project:
        p = Project(compose_cmd, f"agmtest{os.getpid()}{tag}", tmp_path)
        projects.append(p)
        return p
    yield make
    for p in projects:
        p.close()
        print(f"compose logs of {p.name} ({p.workdir / 'compose.log'}), the end:\n{p.log_tail()}")


def _check_report(rep: dict) -> None:
    assert rep["mission_achieved"], rep
    assert rep["structure_ok"], "the model lacks the room's four walls or a mug on a table"
    assert rep["geometry_ok"], f"geometry outside tolerance: {rep['errors']} (tolerances {rep['tolerances_cm']})"
    assert rep["success"]


# -- 1. the experiment ------------------------------------------------------------------------

def test_compose_up_runs_the_papers_experiment(project):
    p = project("a")
    p.up()
    out = p.tool_output("attach", "agm", "demo", "--attach", "-c", CONFIG, "--json", "--timeout", "600",
                        timeout=900)
    rep = json.loads(out)
    _check_report(rep)
    assert rep["plan"] and rep["final_version"] >= 14

    # every container turns healthy (its component's liveliness token is on the router)
    def health():
        return {s: p.inspect(s, "{{.State.Health.Status}}") for s in COMPONENTS}
    wait_for(lambda: set(health().values()) == {"healthy"}, 300, "every container healthy", interval=2)

    # the live view is published on 127.0.0.1 and shows the final model; the router on no host port
    with urllib.request.urlopen(f"http://127.0.0.1:{p.web_port}/state.json", timeout=10) as r:
        assert json.loads(r.read())["version"] == rep["final_version"]
    bindings = json.loads(p.inspect("webview", "{{json .HostConfig.PortBindings}}"))
    assert [b["HostIp"] for b in bindings["8080/tcp"]] == ["127.0.0.1"]
    assert json.loads(p.inspect("router", "{{json .HostConfig.PortBindings}}")) in ({}, None)
    net = _run(["docker", "network", "inspect", "-f", "{{.Internal}}", f"{p.name}_agm"])
    assert net.stdout.strip() == "true"


# -- 2. kills and network cuts ------------------------------------------------------------------

class Watch:
    """The executive's events, as ``agm watch --json`` prints them in its tool container."""

    def __init__(self, proc: Proc):
        self.proc = proc

    def events(self) -> list[dict]:
        out = []
        for line in self.proc.output().splitlines():
            if line.startswith("{"):
                try:
                    out.append(json.loads(line))
                except ValueError:
                    pass            # the line being written
        return out

    def accepted(self) -> list[dict]:
        return [e for e in self.events() if e["event"] == "proposal_accepted"]

    def version(self) -> int:
        return max((e["version"] for e in self.accepted()), default=0)


def test_compose_survives_kills_and_network_cuts(project):
    if os.geteuid() != 0:
        pytest.skip("killing a container's process from the host needs root")
    p = project("b")
    p.up()
    watch = Watch(p.tool("watch", "agm", "watch", "-c", CONFIG, "--json"))
    attach = p.tool("attach", "agm", "demo", "--attach", "-c", CONFIG, "--json", "--timeout", "900")

    def at(version: int) -> None:
        wait_for(lambda: watch.version() >= version, 600, f"model v{version}", interval=0.2,
                 abort=lambda: attach.poll() is not None and f"agm demo --attach exited ({attach.returncode})")

    def crash(service: str) -> None:
        """SIGKILL of the container's process, from the host; its restart policy restarts it."""
        restarts = int(p.inspect(service, "{{.RestartCount}}"))
        os.kill(int(p.inspect(service, "{{.State.Pid}}")), signal.SIGKILL)
        wait_for(lambda: int(p.inspect(service, "{{.RestartCount}}")) > restarts
                 and p.inspect(service, "{{.State.Running}}") == "true", 120, f"Docker to restart {service}")

    def cut(*services: str, seconds: float = 5.0) -> None:
        net = f"{p.name}_agm"
        for s in services:
            assert _run(["docker", "network", "disconnect", net, p.container(s)]).returncode == 0
        time.sleep(seconds)         # kept: the length of the cut is what is tested
        for s in services:
            r = _run(["docker", "network", "connect", "--alias", s, net, p.container(s)])
            assert r.returncode == 0, r.stderr

    at(2)
    crash("executive")
    wait_for(lambda: any(e["event"] == "resumed" for e in watch.events()), 120, "the executive's resumed event")
    at(4)
    crash("planner")
    at(6)
    cut("planner", "unknown")
    at(9)
    crash("unknown")
    at(11)
    assert _run(["docker", "kill", p.container("saccade")]).returncode == 0
    wait_for(lambda: p.inspect("saccade", "{{.State.Running}}") == "false", 60, "saccade to stop")
    p.compose("start", "saccade")

    assert attach.wait(900) == 0, f"agm demo --attach failed:\n{attach.errors()[-3000:]}\n{attach.tail(3000)}"
    rep = json.loads(attach.output())
    _check_report(rep)
    for s in ("executive", "planner", "unknown"):
        assert int(p.inspect(s, "{{.RestartCount}}")) >= 1, s

    # Every version was acknowledged once, in order: an executive that lost an acknowledged change
    # when it was killed would give its version again to another one.  It came back (from its
    # journal) at the version it had acknowledged last, and the versions of its events only grow.
    events = watch.events()
    acked = [e["version"] for e in events if e["event"] == "proposal_accepted"]
    assert acked == list(range(1, rep["final_version"] + 1)), acked
    i = next(i for i, e in enumerate(events) if e["event"] == "resumed")
    before = [e["version"] for e in events[:i] if e["event"] == "proposal_accepted"]
    assert events[i]["version"] == max(before, default=0), (events[i], before)
    versions = [e["version"] for e in events]
    assert versions == sorted(versions), versions
