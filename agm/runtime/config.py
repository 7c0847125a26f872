"""One place that builds a ``zenoh.Config`` from a small dict.

    {"mode": "router" | "peer" | "client",
     "listen": ["tcp/127.0.0.1:7447"], "connect": ["tcp/127.0.0.1:7447"],
     "adminspace": true,
     # the secure profile (configs/mug-secure.toml), all optional:
     "tls_root_ca": "ca.pem",                       # trust this CA for tls/ endpoints
     "tls_certificate": "router.pem", "tls_private_key": "router-key.pem",   # a TLS listener's
     "users_file": "users.txt",                     # user:password lines the router accepts
     "user": "executive", "password": "...",        # this session's credentials
     "access_control": "acl.json5"}                 # zenoh's access_control block, as a file

Multicast scouting is always off (this stack runs on explicit endpoints).  A
peer with no ``listen`` gets its own loopback listener on a free port (two
peers without listeners never see each other); a client waits for its router
instead of failing at once when it is not up yet (``connect_timeout_ms``
overrides that).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import zenoh

MODES = ("router", "peer", "client")


def zenoh_config(spec: dict[str, Any]) -> zenoh.Config:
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
        # wait for the router rather than fail
        c.insert_json5("connect/timeout_ms", json.dumps(int(spec.get("connect_timeout_ms", -1))))
    if spec.get("adminspace"):
        c.insert_json5("adminspace", json.dumps({"enabled": True, "permissions": {"read": True, "write": False}}))
    tls = {"tls_root_ca": "root_ca_certificate", "tls_certificate": "listen_certificate",
           "tls_private_key": "listen_private_key"}
    for k, zk in tls.items():
        if spec.get(k):
            c.insert_json5(f"transport/link/tls/{zk}", json.dumps(str(spec[k])))
    if spec.get("users_file"):
        c.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(spec["users_file"])))
    if spec.get("user"):
        c.insert_json5("transport/auth/usrpwd/user", json.dumps(spec["user"]))
        c.insert_json5("transport/auth/usrpwd/password", json.dumps(spec.get("password", "")))
    if spec.get("access_control"):
        c.insert_json5("access_control", Path(spec["access_control"]).read_text(encoding="utf-8"))
    return c


def component_spec(endpoint: str, role: str, mode: str = "client", listen: str | None = None,
                   security: dict[str, Any] | None = None) -> dict[str, Any]:
    """The zenoh spec of a component of a settings file: the router listens on
    ``listen`` (default ``endpoint``), every other component connects to
    ``endpoint``.  ``security`` holds the secure profile's keys (see above)."""
    sec = dict(security or {})
    if role == "router":
        spec: dict[str, Any] = {"mode": "router", "listen": [listen or endpoint], "adminspace": True}
        for k in ("tls_root_ca", "tls_certificate", "tls_private_key", "users_file", "access_control"):
            if sec.get(k):
                spec[k] = sec[k]
        return spec
    spec = {"mode": mode, "connect": [endpoint]}
    for k in ("tls_root_ca", "user", "password"):
        if sec.get(k):
            spec[k] = sec[k]
    return spec
