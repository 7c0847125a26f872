"""Stacks for tests: real processes over real Zenoh on loopback, and waits that poll.

One stack is ``agm up`` on a settings file written for the test (a free port, its
own state directory), started in its own process group, plus the test's own Zenoh
client.  A test that needs one writes::

    from harness import Stack, executive, planner, agent, wait_for

    def test_something(tmp_path):
        with Stack(tmp_path, "mybot", [executive(), planner()]) as st:
            st.wait_up()                                    # every component's liveliness token
            plan = st.achieved(timeout=40)                  # or wait_for(...) on anything else

``with`` (or ``close()`` in a ``finally``) stops the stack: SIGTERM to the
launcher, then SIGKILL to whatever is left of its process group, so nothing it
started outlives the test, whether the test passed or not.  A stack left open
anyway (an error in a fixture's setup, a test that forgot) is killed when the
session ends (``kill_leftovers``, called from conftest.py).  When the block ends
with an exception the tail of the stack's log is printed, so a failing test's
report shows what the components said (and conftest.py adds the log of every stack
still open, a module-scoped one say, to a failing test's report).

- ``free_port()``: a TCP port free on 127.0.0.1 now.
- ``wait_for(predicate, timeout, what)``: polls ``predicate`` until it returns a
  truthy value and returns that value; on timeout fails naming ``what`` and the
  last value seen.  Use it instead of ``time.sleep`` whenever the test waits for
  something to happen.
- ``router() / executive() / planner() / agent() / component()``: one
  ``[[component]]`` of a settings file, as a dict; ``write_settings`` writes them.
- ``Proc``: any command in its own process group, output to a log file, stopped
  for sure (``agm demo``, ``python -m agm_services.sim``...); ``agm(*args)`` runs an
  ``agm`` command to its end (``agm_cmd`` is its command line).
- ``Client``: the test's Zenoh session (a ``tool`` node): ``model()``, ``plan()``,
  ``ask()``, ``propose()``, ``alive()``, ``wait_alive()``, ``wait_answer()``, ``sync()``, and what it
  heard: ``events``, ``versions`` (of published models) and ``plans``.
- ``Stack(Client)``: ``agm up`` plus a client; ``pids()``, ``launcher_state()``,
  ``cli()``, ``log()``, ``wait_up()``, ``achieved()``, ``wait()`` (wait_for that gives
  up at once, with the log, when the launcher has died), ``proc`` (its Proc).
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
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TypeVar

ROOT = Path(__file__).resolve().parent.parent
GRAMMARS = ROOT / "grammars"
PHENOMENA = GRAMMARS / "phenomena"
MUG, MUG_WORLD, MUG_MISSION = (GRAMMARS / f for f in ("mug.aggl", "mug-world.xml", "mug-mission.aggt"))

T = TypeVar("T")


# -- waiting ----------------------------------------------------------------------------------

class WaitTimeout(AssertionError):
    """What ``wait_for`` raises: an assertion, so a test's report reads as a failed check."""


def wait_for(predicate: Callable[[], T], timeout: float, what: str, interval: float = 0.05,
             abort: Callable[[], str | None] | None = None) -> T:
    """Call ``predicate()`` every ``interval`` s until it returns something truthy, and
    return that.  After ``timeout`` s fail with a message naming ``what`` and the last
    value seen.  ``abort()``, when given, is asked between polls: a string it returns
    ends the wait at once (the thing waited for cannot happen any more) with that text."""
    end = time.monotonic() + timeout
    last: object = None
    while True:
        last = predicate()
        if last:
            return last
        if abort is not None and (why := abort()):
            raise WaitTimeout(f"gave up waiting for {what}: {why}; last value seen: {_short(last)}")
        if time.monotonic() >= end:
            raise WaitTimeout(f"timed out after {timeout:g} s waiting for {what}; last value seen: {_short(last)}")
        time.sleep(interval)


def _short(v: object, n: int = 300) -> str:
    r = repr(v)
    return r if len(r) <= n else r[:n] + "..."


def free_port() -> int:
    """A TCP port nobody listens on at 127.0.0.1 (now: bind it soon)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# -- settings files ----------------------------------------------------------------------------

def component(name: str, role: str, **kw) -> dict:
    """One ``[[component]]``; paths may be Path objects (written as absolute paths)."""
    return {"name": name, "role": role, **{k: str(v) if isinstance(v, Path) else v for k, v in kw.items()}}


def router(name: str = "router", **kw) -> dict:
    return component(name, "router", **kw)


def executive(grammar: Path = MUG, world: Path = MUG_WORLD, mission: Path = MUG_MISSION, name: str = "executive",
              **kw) -> dict:
    """The executive; by default on the paper's mug grammar, world and mission."""
    return component(name, "executive", grammar=grammar, world=world, mission=mission, **kw)


def planner(grammar: Path = MUG, name: str = "planner", **kw) -> dict:
    return component(name, "planner", grammar=grammar, **kw)


def agent(name: str, rules: Iterable[str], grammar: Path = MUG, **kw) -> dict:
    return component(name, "agent", grammar=grammar, rules=list(rules), **kw)


def write_settings(path: Path, robot: str, components: list[dict], endpoint: str, state_dir: Path | None = None,
                   mode: str = "client", **zenoh) -> Path:
    """A settings file (agm/runtime/settings.py) for ``components`` on ``endpoint``;
    ``state_dir`` defaults to ``state`` beside the file."""
    import tomli_w
    data = {"robot": robot, "state_dir": str(state_dir or path.parent / "state"),
            "zenoh": {"endpoint": endpoint, "mode": mode, **zenoh}, "component": components}
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    return path


# -- processes ----------------------------------------------------------------------------------

_LIVE: set[Proc] = set()
_LIVE_LOCK = threading.Lock()


def clean_env(**extra: str) -> dict[str, str]:
    """This process's environment without the AGM_* overrides a developer's shell may
    hold, with ``extra`` on top, and the project on PYTHONPATH."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("AGM_")}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    env.update(extra)
    return env


class Proc:
    """``cmd`` in its own process group (``start_new_session``), stdout and stderr to
    ``log`` (or stderr to its own file ``err``), killed with the parent (PR_SET_PDEATHSIG)
    and, by ``stop()``, for sure: SIGTERM (or ``sig``), a grace, then SIGKILL to the
    whole group, so every process it started goes with it."""

    def __init__(self, cmd: list[str], log: Path, env: dict | None = None, cwd: Path = ROOT,
                 err: Path | None = None):
        from agm.runtime.launcher import die_with_parent
        self.cmd, self.log_path, self.err_path = cmd, Path(log), Path(err) if err else None
        self._out = open(self.log_path, "wb")  # closed by stop()
        self._err = open(self.err_path, "wb") if self.err_path else None
        self.proc = subprocess.Popen(cmd, cwd=cwd, env=env if env is not None else clean_env(),
                                     stdin=subprocess.DEVNULL, stdout=self._out,
                                     stderr=self._err or subprocess.STDOUT, start_new_session=True,
                                     preexec_fn=die_with_parent)
        self.pid = self.proc.pid
        with _LIVE_LOCK:
            _LIVE.add(self)

    def poll(self) -> int | None:
        return self.proc.poll()

    @property
    def returncode(self) -> int | None:
        return self.proc.returncode

    def wait(self, timeout: float) -> int:
        return self.proc.wait(timeout=timeout)

    def signal_group(self, sig: int) -> None:
        """``sig`` to the whole process group (what Ctrl-C in a terminal does)."""
        os.killpg(self.pid, sig)

    def output(self) -> str:
        """Everything written to the log so far."""
        try:
            return self.log_path.read_text(errors="replace")
        except OSError:
            return ""

    def errors(self) -> str:
        try:
            return self.err_path.read_text(errors="replace") if self.err_path else ""
        except OSError:
            return ""

    def tail(self, n: int = 6000) -> str:
        return self.output()[-n:]

    def stop(self, grace: float = 10.0, sig: int = signal.SIGTERM) -> int | None:
        """Stop it (``sig``, then SIGKILL after ``grace`` s) and whatever is left of its group."""
        if self.proc.poll() is None:
            try:
                self.proc.send_signal(sig)
                self.proc.wait(timeout=grace)
            except (subprocess.TimeoutExpired, ProcessLookupError):
                pass
        try:  # whatever is left of the group we started, the launcher's children included
            os.killpg(self.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            pass
        for f in (self._out, self._err):
            if f is not None and not f.closed:
                f.close()
        with _LIVE_LOCK:
            _LIVE.discard(self)
        return self.proc.returncode

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


def kill_leftovers() -> list[list[str]]:
    """Kill every Proc still running (their whole groups); the commands killed."""
    with _LIVE_LOCK:
        left = list(_LIVE)
    for p in left:
        p.stop(grace=2.0)
    return [p.cmd for p in left]


_STACKS: set[Stack] = set()


def open_stack_logs(n: int = 6000) -> list[tuple[str, str]]:
    """(robot, log tail) of every stack still open: for a failing test's report."""
    with _LIVE_LOCK:
        stacks = sorted(_STACKS, key=lambda s: s.robot)
    return [(s.robot, s.dump_log(n)) for s in stacks]


def agm_cmd(*args: str | Path) -> list[str]:
    """The ``agm`` command line with this interpreter."""
    return [sys.executable, "-m", "agm.cli", *map(str, args)]


def agm(*args: str | Path, cwd: Path | None = None, timeout: float = 120,
        env: dict | None = None) -> subprocess.CompletedProcess:
    """``agm ARGS`` run to its end as a user runs it (text output captured)."""
    return subprocess.run(agm_cmd(*args), capture_output=True, text=True, cwd=cwd or ROOT,
                          env=env if env is not None else clean_env(), timeout=timeout)


# -- the test's Zenoh client ------------------------------------------------------------------

def sync(node, timeout: float = 2.0) -> None:
    """A round trip through the router from ``node`` (a liveliness query, which the
    router answers): the router has handled everything the session declared before it
    (a subscriber, say: from now on what is published reaches it).  Without it a
    sample published just after ``subscribe`` can miss the new subscriber."""
    node.alive(timeout=timeout)


class Client:
    """A ``tool`` session on ``endpoint`` for ``robot``, recording what the executive
    publishes: ``events`` (dicts), ``versions`` (of each published model), ``plans``."""

    def __init__(self, robot: str, endpoint: str, mode: str = "client", security: dict | None = None,
                 name: str = "pytest", connect_timeout: float = 60.0):
        from agm.runtime.node import Node
        from agm.runtime.protocol import decode_event, decode_model, decode_plan
        self.robot, self.endpoint = robot, endpoint
        self.node = Node(robot, {"mode": mode, "connect": [endpoint], "connect_timeout_ms": int(connect_timeout * 1000),
                                 **(security or {})}, "tool", name, token=False)
        self.keys = self.node.keys
        self.events: list[dict] = []
        self.versions: list[int] = []
        self.plans: list = []
        k = self.keys
        self.node.subscribe(k.events, lambda s: self.events.append(decode_event(s.payload.to_bytes()).to_dict()))
        self.node.subscribe(k.model, lambda s: self.versions.append(decode_model(s.payload.to_bytes()).version))
        self.node.subscribe(k.plan, lambda s: self.plans.append(decode_plan(s.payload.to_bytes())))

    # -- queries ---------------------------------------------------------------------------
    def model(self, timeout: float = 2.0):
        """The executive's model (a WorldModel), or None when nothing answers."""
        from agm.runtime.protocol import decode_model
        a = self.node.get_one(self.keys.model, timeout=timeout)
        return decode_model(a.payload) if a is not None and a.ok else None

    def plan(self, timeout: float = 2.0):
        """The executive's plan (a PlanMsg), or None."""
        from agm.runtime.protocol import decode_plan
        a = self.node.get_one(self.keys.plan, timeout=timeout)
        return decode_plan(a.payload) if a is not None and a.ok else None

    def ask(self, key: str, payload: bytes | None, timeout: float = 5.0):
        """The first answer on ``key`` (an Answer, ok or error); fails when none comes."""
        a = self.node.get_one(key, payload, timeout)
        assert a is not None, f"no reply on {key} within {timeout:g} s"
        return a

    def propose(self, model, base_version: int, agent: str = "pytest", timeout: float = 10.0):
        """Propose ``model`` as ``agent``; the executive's ProposalReply."""
        from agm.runtime.protocol import Proposal, decode_proposal_reply, encode_proposal
        a = self.ask(self.keys.proposal(agent), encode_proposal(Proposal(agent, base_version, model)), timeout)
        assert a.ok, f"error reply to a proposal: {a.payload[:300]!r}"
        return decode_proposal_reply(a.payload)

    def alive(self, selector: str | None = None, timeout: float = 1.0) -> list[str]:
        """Keys of the live liveliness tokens (default: all of this robot's)."""
        return self.node.alive(selector, timeout=timeout)

    def alive_components(self) -> set[tuple[str, str]]:
        """(role, name) of every live component of this robot."""
        out = {self.keys.parse_alive(k) for k in self.alive()}
        out.discard(None)
        return out

    def subscribe(self, key: str, callback) -> None:
        """Subscribe, and return once the router routes to the new subscriber (``sync``)."""
        self.node.subscribe(key, callback)
        self.sync()

    def sync(self) -> None:
        sync(self.node)

    # -- waits -----------------------------------------------------------------------------
    def wait(self, predicate: Callable[[], T], timeout: float, what: str) -> T:
        return wait_for(predicate, timeout, what)

    def wait_alive(self, *components: tuple[str, str], timeout: float = 30.0) -> set[tuple[str, str]]:
        """Until each (role, name) has its liveliness token.  A service declares it after
        its queryables, so the router routes queries to it; but this session may learn of
        a queryable a moment after the router does, and a query it sends before that gets
        no answer at once: query through ``wait_answer`` (or a wait) right after this."""
        want = set(components)
        return self.wait(lambda: (live := self.alive_components()) >= want and live, timeout,
                         f"liveliness of {sorted(want)}")

    def wait_answer(self, key: str, payload: bytes | None = None, timeout: float = 30.0, what: str | None = None):
        """Until a query on ``key`` gets an ok answer; that Answer."""
        return self.wait(lambda: (a := self.node.get_one(key, payload, timeout=2.0)) is not None and a.ok and a,
                         timeout, what or f"an answer on {key}")

    def achieved(self, timeout: float = 30.0):
        """Until the executive's plan says the mission is achieved; that plan."""
        return self.wait(lambda: (p := self.plan()) is not None and p.mission_achieved and p, timeout,
                         "the mission to be achieved")

    def close(self) -> None:
        self.node.close()


# -- a stack: agm up + a client -----------------------------------------------------------------

class Stack(Client):
    """``agm up`` on a settings file, in its own process group, and the test's Client.

    ``components``: the ``[[component]]`` dicts (router(), executive(), ...); a router
    is put first unless the list has one or the stack joins another's (``endpoint``
    given).  Or ``settings``: an existing file, whose endpoint and state directory are
    overridden (AGM_ZENOH_ENDPOINT, AGM_STATE_DIR) with the stack's.  ``env``: more
    environment for the launcher and ``cli()``; ``security``: the client's login (the
    secure profile); ``timeout``: how long the client waits for the router."""

    def __init__(self, tmp: Path, robot: str, components: list[dict] | None = None, *,
                 endpoint: str | None = None, settings: Path | None = None, mode: str = "client",
                 env: dict | None = None, security: dict | None = None, timeout: float = 60.0):
        self.tmp, self.robot = Path(tmp), robot
        own_router = endpoint is None
        self.endpoint = endpoint or f"tcp/127.0.0.1:{free_port()}"
        self.state_dir = self.tmp / "state"
        if settings is None:
            comps = list(components or [])
            if own_router and not any(c["role"] == "router" for c in comps):
                comps.insert(0, router())
            settings = write_settings(self.tmp / f"{robot}.toml", robot, comps, self.endpoint, self.state_dir, mode)
        self.settings = Path(settings)
        self.env = clean_env(AGM_STATE_DIR=str(self.state_dir), AGM_ZENOH_ENDPOINT=self.endpoint, **(env or {}))
        self.proc = Proc(agm_cmd("up", self.settings), self.tmp / "stack.log", self.env)
        try:
            super().__init__(robot, self.endpoint, mode, security, connect_timeout=timeout)
        except Exception as e:
            tail = self.proc.tail()
            self.proc.stop()
            raise AssertionError(f"the test's client could not reach {self.endpoint}: {e}; stack log:\n{tail}") \
                from e
        except BaseException:
            self.proc.stop()
            raise
        with _LIVE_LOCK:
            _STACKS.add(self)

    # -- the processes --------------------------------------------------------------------
    @property
    def pid_file(self) -> Path:
        """The launcher's pid file (agm/runtime/launcher.py)."""
        return self.state_dir / "launcher.json"

    def launcher_state(self) -> dict:
        """The pid file's contents: each component's name, role, pid and restarts."""
        return json.loads(self.pid_file.read_text())

    def pids(self) -> dict[str, int]:
        """Each component's current pid ({} until the pid file is written)."""
        try:
            return {c["name"]: c["pid"] for c in self.launcher_state()["components"]}
        except (OSError, ValueError, KeyError):
            return {}

    def components(self) -> list[dict]:
        """The settings file's components (as the launcher reads them)."""
        from agm.runtime.settings import load_settings
        return load_settings(self.settings).components

    def log(self) -> str:
        """The launcher's output: every component's lines, prefixed with its name."""
        return self.proc.output()

    def dump_log(self, n: int = 6000) -> str:
        return self.proc.tail(n)

    def cli(self, *args: str, timeout: float = 30) -> subprocess.CompletedProcess:
        """``agm ARGS -c SETTINGS`` as a user runs it, in the stack's environment."""
        return agm(*args, "-c", self.settings, timeout=timeout, env=self.env)

    # -- waits -----------------------------------------------------------------------------
    def _launcher_gone(self) -> str | None:
        rc = self.proc.poll()
        return None if rc is None else f"agm up exited with {rc}; log:\n{self.dump_log(3000)}"

    def wait(self, predicate: Callable[[], T], timeout: float, what: str) -> T:
        """wait_for, but giving up at once (with the log) when ``agm up`` has exited."""
        return wait_for(predicate, timeout, what, abort=self._launcher_gone)

    def wait_up(self, timeout: float = 60.0) -> set[tuple[str, str]]:
        """Until every component of the settings file has its liveliness token and, when
        the stack has an executive, this session gets its model."""
        comps = self.components()
        live = self.wait_alive(*((c["role"], c["name"]) for c in comps), timeout=timeout)
        if any(c["role"] == "executive" for c in comps):
            self.wait_answer(self.keys.model, timeout=timeout, what="the executive's model")
        return live

    def close(self) -> None:
        with _LIVE_LOCK:
            _STACKS.discard(self)
        try:
            super().close()
        finally:
            self.proc.stop()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None and not issubclass(exc_type, (KeyboardInterrupt, GeneratorExit)):
            print(f"--- {self.robot}: the stack's log (last 6000 characters) ---\n{self.dump_log()}")
        self.close()
