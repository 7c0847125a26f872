"""The operator's side: what ``agm status``, ``agm model``, ``agm plan-show``,
``agm watch``, ``agm propose`` and ``agm mission`` do, as plain functions
returning plain data."""

from __future__ import annotations

import json
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import zenoh

from ..worldio import load_world
from .node import Node
from .protocol import (
    Proposal,
    ProtocolError,
    decode_event,
    decode_mission,
    decode_mission_reply,
    decode_model,
    decode_plan,
    decode_proposal_reply,
    encode_mission,
    encode_proposal,
)


class ToolError(RuntimeError):
    """The answer was not what the protocol says."""


class Unreachable(ToolError):
    """No router to connect to, or nothing answered on a key: the stack is not up."""


# An operator tool gives up on a router that does not answer after this long
# (seconds; AGM_CONNECT_TIMEOUT overrides), instead of waiting forever.
CONNECT_TIMEOUT = 3.0


def tool_node(robot: str, endpoint: str, security: dict[str, Any] | None = None) -> Node:
    timeout = float(os.environ.get("AGM_CONNECT_TIMEOUT") or CONNECT_TIMEOUT)
    spec = {"mode": "client", "connect": [endpoint], "connect_timeout_ms": int(timeout * 1000),
            **(security or {})}
    try:
        return Node(robot, spec, "tool", f"tool-{os.getpid()}", token=False)
    except zenoh.ZError as e:
        login = (f", or it refused the login of {spec['user']!r} (secure profile: AGM_ZENOH_USER, "
                 f"AGM_ZENOH_PASSWORD or <secrets_dir>/<user>.password)") if spec.get("user") else ""
        raise Unreachable(f"no Zenoh router answered at {endpoint} within {timeout:g} s "
                          f"(is the stack up? `agm up SETTINGS`{login}): {str(e).split(' at ')[0]}") from None


def _one(node: Node, key: str, payload: bytes | None = None, timeout: float = 3.0) -> bytes:
    a = node.get_one(key, payload, timeout)
    if a is None:
        raise Unreachable(f"nothing answered on {key} within {timeout:g} s (is the executive running?)")
    if not a.ok:
        raise ToolError(f"{key}: error reply: {a.payload[:300]!r}")
    return a.payload


def get_model(node: Node) -> dict[str, Any]:
    return decode_model(_one(node, node.keys.model)).to_dict()


def get_plan(node: Node) -> dict[str, Any]:
    return decode_plan(_one(node, node.keys.plan)).to_dict()


def status(node: Node, pid_file: Path | None) -> dict[str, Any]:
    k = node.keys
    components: list[dict[str, Any]] = []
    out: dict[str, Any] = {"robot": k.robot, "version": None, "mission_achieved": None, "components": components}
    try:
        out["version"] = get_model(node)["version"]
        out["mission_achieved"] = get_plan(node)["mission_achieved"]
    except ToolError as e:
        out["error"] = str(e)
    live = {p for p in map(k.parse_alive, node.alive()) if p is not None}
    listed: set[tuple[str, str]] = set()
    if pid_file is not None and pid_file.exists():
        for c in json.loads(pid_file.read_text()).get("components", []):
            listed.add((c["role"], c["name"]))
            components.append({"name": c["name"], "role": c["role"], "pid": c["pid"],
                               "alive": (c["role"], c["name"]) in live})
    for role, name in sorted(live - listed):
        if role != "tool":
            components.append({"name": name, "role": role, "pid": None, "alive": True})
    return out


def discover(node: Node, timeout: float = 1.0) -> dict[str, list[dict[str, str]]]:
    """Every robot on the router with its live components, from their liveliness
    tokens (``agm/<robot>/alive/<role>/<name>``); tools left out."""
    found: dict[str, list[dict[str, str]]] = {}
    for key in node.alive("agm/*/alive/**", timeout=timeout):
        parts = key.split("/")
        if len(parts) == 5 and parts[0] == "agm" and parts[2] == "alive" and parts[3] != "tool":
            found.setdefault(parts[1], []).append({"role": parts[3], "name": parts[4]})
    return {r: sorted(cs, key=lambda c: (c["role"], c["name"])) for r, cs in sorted(found.items())}


def propose(node: Node, world_file: str, base_version: int | None = None,
            agent: str = "operator") -> dict[str, Any]:
    model = load_world(world_file)
    if base_version is None:
        base_version = get_model(node)["version"]
    payload = encode_proposal(Proposal(agent, base_version, model))
    return decode_proposal_reply(_one(node, node.keys.proposal(agent), payload, timeout=10.0)).to_dict()


def mission(node: Node, mission_file: str | None = None) -> dict[str, Any]:
    if mission_file is None:
        payload = _one(node, node.keys.mission)
        return {"text": decode_mission(payload)}
    text = Path(mission_file).read_text(encoding="utf-8")
    return decode_mission_reply(_one(node, node.keys.mission, encode_mission(text), timeout=10.0))


def watch(node: Node, on_event: Callable[[dict[str, Any]], object], count: int | None = None,
          timeout: float | None = None) -> int:
    """Call on_event(dict) for each event until ``count`` events or ``timeout`` s."""
    done = threading.Event()
    seen = [0]

    def on(sample: zenoh.Sample) -> None:
        try:
            e = decode_event(sample.payload.to_bytes()).to_dict()
        except ProtocolError as err:
            e = {"event": "undecodable", "detail": {"reason": str(err)}}
        on_event(e)
        seen[0] += 1
        if count is not None and seen[0] >= count:
            done.set()

    node.subscribe(node.keys.events, on)
    try:
        done.wait(timeout)
    except KeyboardInterrupt:
        pass
    return seen[0]


def format_event(e: dict[str, Any]) -> str:
    """One readable line per event (``agm watch``); ``--json`` gives the events whole."""
    t = time.strftime("%H:%M:%S", time.localtime(e.get("time", 0)))
    d = e.get("detail") or {}
    name = e.get("event")
    if name == "plan":
        rules = d.get("rules") or [s.get("rule") for s in d.get("steps", []) if isinstance(s, dict)]
        shown = ", ".join(map(str, rules[:6])) + (f", ... ({len(rules) - 6} more)" if len(rules) > 6 else "")
        what = (f"plan: {len(rules)} steps, cost {d.get('cost', 0):g} ({d.get('status')}, {d.get('planner', '?')}, "
                f"{float(d.get('seconds', 0)) * 1000:.0f} ms)" + (f": {shown}" if shown else ""))
        if d.get("missing_agents"):
            what += f"; no agent for {', '.join(d['missing_agents'])}"
    elif name == "proposal_accepted":
        what = f"accepted from {d.get('agent')}: {', '.join(map(str, d.get('rules', []))) or 'no rule'}"
    elif name == "proposal_rejected":
        what = f"rejected from {d.get('agent')} ({d.get('code')}): {d.get('reason', '')}"
    else:
        what = f"{name} " + " ".join(f"{k}={_short(v)}" for k, v in d.items())
    return f"{t} v{e.get('version', '?')} {e.get('source', '?')}: {what}".rstrip()


def _short(v: Any, n: int = 80) -> str:
    s = str(v)
    return s if len(s) <= n else s[: n - 3] + "..."
