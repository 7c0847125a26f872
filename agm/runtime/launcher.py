"""``agm up SETTINGS``: each component of a settings file as its own process.

The router starts first (the launcher waits until its port accepts
connections), then the rest in file order.  A component that dies is
restarted as compose's restart policies would (``restart = "on-failure"``,
the default, "always" or "no"), with a back-off that grows from 0.5 s to 5 s
and resets once a component has stayed up 10 s.  Each output line is printed
prefixed with the component's name.  SIGINT / SIGTERM stop every component
(SIGTERM, then SIGKILL after 5 s).  The pid file ``<state_dir>/launcher.json``
lists the components and their current pids, for ``agm status``.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import IO, Any, TextIO

import agm

from .lock import Locked, hold
from .settings import Settings, load_settings

# the repository's services/ directory, installed as the package agm_services
MODULES = {"router": "agm_services.router", "executive": "agm_services.executive",
           "planner": "agm_services.planner", "agent": "agm_services.agents", "sim": "agm_services.sim",
           "perception": "agm_services.perception", "webview": "agm_services.webview"}
POLICIES = ("on-failure", "always", "no")


def die_with_parent() -> None:
    """In a child before exec (Linux): get SIGTERM when the parent dies, so a
    launcher killed with -9 leaves no orphans behind."""
    try:
        import ctypes
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


@dataclass
class Child:
    comp: dict[str, Any]
    proc: subprocess.Popen[bytes] | None = None
    started: float = 0.0
    restarts: int = 0
    next_start: float = 0.0

    @property
    def name(self) -> str:
        name: str = self.comp["name"]
        return name


class Launcher:
    def __init__(self, settings: Settings, out: TextIO | None = None):
        self.settings = settings
        self.out = out or sys.stdout
        # where the running agm package lives (a checkout or site-packages): children import
        # the same code, from wherever the settings file is
        self.root = Path(agm.__file__).resolve().parent.parent
        self.children = [Child(c) for c in settings.components]
        for c in self.children:
            if c.comp.get("restart", "on-failure") not in POLICIES:
                raise ValueError(f"{settings.path}: component {c.name}: restart must be one of {POLICIES}")
        self.stopping = threading.Event()
        self.lock: IO[str] | None = None     # the state directory's, held by `up` while running
        self._print_lock = threading.Lock()

    def say(self, line: str) -> None:
        with self._print_lock:
            print(line, file=self.out, flush=True)

    def command(self, comp: dict[str, Any]) -> list[str]:
        if "command" in comp:
            return list(comp["command"])
        return [sys.executable, "-u", "-m", MODULES[comp["role"]], str(self.settings.path), "--name", comp["name"]]

    def start(self, child: Child) -> None:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(self.root), env.get("PYTHONPATH")]))
        child.proc = subprocess.Popen(self.command(child.comp), cwd=self.settings.path.parent, env=env,
                                      stdin=subprocess.DEVNULL,
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                      preexec_fn=die_with_parent if sys.platform == "linux" else None)
        child.started = time.monotonic()
        threading.Thread(target=self._pump, args=(child.name, child.proc), daemon=True).start()
        self.say(f"launcher | started {child.name} ({child.comp['role']}) pid {child.proc.pid}")
        self.write_pids()

    def _pump(self, name: str, proc: subprocess.Popen[bytes]) -> None:
        assert proc.stdout is not None  # started with stdout=PIPE
        for raw in proc.stdout:
            self.say(f"{name:>12} | {raw.decode(errors='replace').rstrip()}")

    def write_pids(self) -> None:
        d = {"launcher_pid": os.getpid(), "settings": str(self.settings.path), "robot": self.settings.robot,
             "components": [{"name": c.name, "role": c.comp["role"], "pid": c.proc.pid if c.proc else None,
                             "restarts": c.restarts} for c in self.children]}
        path = self.settings.pid_file
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(d, indent=2))
        os.replace(tmp, path)

    def wait_port(self, timeout: float = 10.0) -> bool:
        host, port = _host_port(self.settings.endpoint)
        end = time.monotonic() + timeout
        while time.monotonic() < end and not self.stopping.is_set():
            try:
                with socket.create_connection((host, port), timeout=0.5):
                    return True
            except OSError:
                time.sleep(0.1)
        return False

    def run(self) -> int:
        for c in sorted(self.children, key=lambda c: c.comp["role"] != "router"):
            if self.stopping.is_set():
                break
            self.start(c)
            if c.comp["role"] == "router" and not self.wait_port():
                self.say(f"launcher | router {c.name} is not listening on {self.settings.endpoint}")
        while not self.stopping.wait(0.2):
            now = time.monotonic()
            for c in self.children:
                if c.proc is None or c.proc.poll() is None:
                    continue
                rc = c.proc.returncode
                policy = c.comp.get("restart", "on-failure")
                if policy == "no" or (policy == "on-failure" and rc == 0):
                    continue
                if c.next_start == 0.0:
                    up = now - c.started
                    delay = 0.5 if up > 10 else min(5.0, 0.5 * 2 ** min(c.restarts, 4))
                    c.next_start = now + delay
                    self.say(f"launcher | {c.name} exited with {rc}; restarting in {delay:g} s")
                elif now >= c.next_start:
                    c.next_start = 0.0
                    c.restarts += 1
                    self.start(c)
        return self.stop_all()

    def stop_all(self) -> int:
        # Everything but the router first, so that sessions close while it still routes.
        children = [c for c in self.children if c.proc is not None and c.proc.poll() is None]
        for group in ([c for c in children if c.comp["role"] != "router"],
                      [c for c in children if c.comp["role"] == "router"]):
            alive = [c.proc for c in group if c.proc is not None]  # all of them: children are running
            for p in alive:
                p.send_signal(signal.SIGTERM)
            end = time.monotonic() + 5.0
            for p in alive:
                try:
                    p.wait(timeout=max(0.1, end - time.monotonic()))
                except subprocess.TimeoutExpired:
                    self.say(f"launcher | pid {p.pid} did not stop; killing it")
                    p.kill()
                    p.wait()
        try:
            self.settings.pid_file.unlink()
        except OSError:
            pass
        self.say("launcher | all components stopped")
        return 0


def _host_port(endpoint: str) -> tuple[str, int]:
    # tcp/127.0.0.1:7447 -> ("127.0.0.1", 7447)
    addr = endpoint.split("/", 1)[-1]
    host, _, port = addr.rpartition(":")
    return host.strip("[]"), int(port)


def up(settings_path: str) -> int:
    settings = load_settings(settings_path)
    try:
        # held until this process ends: a second `agm up` on the same state would start a
        # second executive on the same journal and robot
        lock = hold(settings.state_dir / "launcher.lock", f"state directory {settings.state_dir}")
    except Locked as e:
        print(f"error: another `agm up` runs on these settings: {e}", file=sys.stderr)
        return 2
    launcher = Launcher(settings)
    launcher.lock = lock

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        launcher.stopping.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return launcher.run()
