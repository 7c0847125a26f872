"""One place that builds a ``zenoh.Config`` from a small dict.

    {"mode": "router" | "peer" | "client",
     "listen": ["tcp/127.0.0.1:7447"], "connect": ["tcp/127.0.0.1:7447"],
     "adminspace": true}

Multicast scouting is always off (this stack runs on explicit endpoints).  A
peer with no ``listen`` gets its own loopback listener on a free port (two
peers without listeners never see each other); a client waits for its router
instead of failing at once when it is not up yet.
"""

from __future__ import annotations

import json

import zenoh

MODES = ("router", "peer", "client")


def zenoh_config(spec: dict) -> zenoh.Config:
    mode = spec.get("mode", "client")
    if mode not in MODES:
        raise ValueError(f"zenoh mode {mode!r} is not one of {', '.join(MODES)}")
    listen = list(spec.get("listen") or [])
    connect = list(spec.get("connect") or [])
    if mode == "peer" and not listen:
        listen = ["tcp/127.0.0.1:0"]
    if mode == "client" and not connect:
        raise ValueError("a zenoh client needs 'connect' endpoints")
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("scouting/multicast/enabled", "false")
    if listen:
        c.insert_json5("listen/endpoints", json.dumps(listen))
    if connect:
        c.insert_json5("connect/endpoints", json.dumps(connect))
        c.insert_json5("connect/timeout_ms", "-1")  # wait for the router rather than fail
    if spec.get("adminspace"):
        c.insert_json5("adminspace", json.dumps({"enabled": True, "permissions": {"read": True, "write": False}}))
    return c


def component_spec(endpoint: str, role: str, mode: str = "client") -> dict:
    """The zenoh spec of a component of a settings file: the router listens on
    ``endpoint``, every other component connects to it."""
    if role == "router":
        return {"mode": "router", "listen": [endpoint], "adminspace": True}
    return {"mode": mode, "connect": [endpoint]}
