"""Settings files (TOML, stdlib ``tomllib``): one file describes a robot's stack.

    robot = "mug"
    state_dir = "../state/mug"          # journal, snapshot, launcher pid file
    [zenoh]
    endpoint = "tcp/127.0.0.1:7447"     # the router every other component connects to
    mode = "client"                     # or "peer"
    listen = "tcp/0.0.0.0:7447"         # optional: the router's listener, when it differs from endpoint
    secrets_dir = "secure/secrets"      # optional (secure profile): TLS + user/password, see below
    access_control = "secure/acl.json5" # optional (secure profile): the router's ACL
    [[component]]
    name = "executive"
    role = "executive"                  # router | executive | planner | agent
    grammar = "../grammars/mug.aggl"    # paths are relative to the settings file
    ...

The secure profile (configs/mug-secure.toml): ``secrets_dir`` holds ``ca.pem``
(every component trusts it), ``router.pem`` + ``router-key.pem`` (the router's
TLS listener), ``users.txt`` (``user:password`` lines the router accepts) and
``<user>.password`` (one component's own password; its user is the component's
``zenoh_user``, default its name).  ``python -m agm.runtime.secrets DIR USER...``
makes a throwaway set.

Environment overrides (for tests, containers and ad-hoc runs):
``AGM_ZENOH_ENDPOINT``, ``AGM_ZENOH_LISTEN``, ``AGM_STATE_DIR``,
``AGM_SECRETS_DIR``; tools log in as ``AGM_ZENOH_USER`` (default
``operator``) with ``AGM_ZENOH_PASSWORD`` or ``<secrets_dir>/<user>.password``.
"""

from __future__ import annotations

import difflib
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .protocol import ROLES, ProtocolError, check_name

PATH_KEYS = ("grammar", "world", "mission")
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


class SettingsError(ValueError):
    """A settings file is wrong; the message names file and key."""


@dataclass
class Settings:
    path: Path
    robot: str
    state_dir: Path
    endpoint: str
    mode: str
    components: list[dict[str, Any]] = field(default_factory=list)
    listen: str | None = None
    secrets_dir: Path | None = None
    access_control: Path | None = None

    def component(self, name: str) -> dict[str, Any]:
        for c in self.components:
            if c["name"] == name:
                return c
        raise SettingsError(f"{self.path}: no component named {name!r}")

    def security(self, user: str | None, role: str) -> dict[str, Any]:
        """The secure profile's part of a component's zenoh spec ({} when off)."""
        out: dict[str, Any] = {}
        if self.secrets_dir is not None:
            d = self.secrets_dir
            out["tls_root_ca"] = str(d / "ca.pem")
            if role == "router":
                out.update(tls_certificate=str(d / "router.pem"), tls_private_key=str(d / "router-key.pem"),
                           users_file=str(d / "users.txt"))
            elif user:
                out["user"] = user
                pw = os.environ.get("AGM_ZENOH_PASSWORD") if role == "tool" else None
                if pw is None:
                    f = d / f"{user}.password"
                    try:
                        pw = f.read_text(encoding="utf-8").strip()
                    except OSError as e:
                        raise SettingsError(f"{self.path}: cannot read {f}: {e.strerror}") from None
                out["password"] = pw
        if role == "router" and self.access_control is not None:
            out["access_control"] = str(self.access_control)
        return out

    def tool_security(self) -> dict[str, Any]:
        return self.security(os.environ.get("AGM_ZENOH_USER", "operator"), "tool")

    @property
    def pid_file(self) -> Path:
        return self.state_dir / "launcher.json"


# Every key a settings file may hold; anything else is a typo, reported before anything starts.
TOP_KEYS = {"robot": str, "state_dir": str, "zenoh": dict, "component": list}
ZENOH_KEYS = {"endpoint": str, "listen": (str, list), "mode": str, "secrets_dir": str, "access_control": str}
COMPONENT_KEYS: dict[str, type | tuple[type, ...]] = {
    "name": str, "role": str, "restart": str, "command": list, "mode": str, "zenoh_user": str,
    "grammar": str, "world": str, "mission": str, "real_mission": str,               # executive (demo), planner
    "planner_timeout": (int, float), "local_verify": (int, float), "mode_planning": str, "snapshot_every": int,
    "checkpoint_every": int, "keep_segments": int, "recent_versions": int,
    "attributes_batch": int, "attributes_delay": (int, float),
    "proposals_batch": int, "proposals_delay": (int, float), "replan_delay": (int, float),
    "kind": str, "rules": list, "delay": (int, float),                               # agents
    "seed": int, "speed": (int, float), "stream_hz": (int, float), "width": int, "height": int,   # sim
    "noise": (int, float), "nearest": str, "mug_on": (int, str), "colour": bool,
    "sensor": (str, dict), "clutter": bool,
    "cloud_timeout": (int, float),                                                   # perception
    "host": str, "port": int,                                                        # webview
}


def _check_keys(d: dict[str, Any], known: dict[str, Any], at: str, text: str, open_: bool = False) -> None:
    """Unknown keys and wrong types, as ``file:line: message`` (line of the key's first use).
    ``open_``: other keys are allowed (an agent's own settings, which the agent checks)."""
    for k, v in d.items():
        where = f"{at}:{_line_of(text, k)}"
        if k not in known and open_:
            continue
        if k not in known:
            near = difflib.get_close_matches(k, known, n=1)
            raise SettingsError(f"{where}: unknown key {k!r}" + (f" (did you mean {near[0]!r}?)" if near else ""))
        want = known[k]
        if isinstance(v, bool) and want in (int, float, (int, float)):
            raise SettingsError(f"{where}: {k} must be a number, got {v!r}")
        if not isinstance(v, want):
            names = " or ".join(x.__name__ for x in (want if isinstance(want, tuple) else (want,)))
            raise SettingsError(f"{where}: {k} must be {names}, got {v!r}")


def _line_of(text: str, key: str) -> int:
    m = re.search(rf"^\s*{re.escape(key)}\s*=", text, re.M)
    return text.count("\n", 0, m.start()) + 1 if m else 1


def load_settings(path: str | os.PathLike[str]) -> Settings:
    p = Path(path).resolve()
    try:
        text = p.read_text(encoding="utf-8")
        data = tomllib.loads(text)
    except OSError as e:
        raise SettingsError(f"{p}: cannot read settings: {e.strerror}") from None
    except tomllib.TOMLDecodeError as e:
        raise SettingsError(f"{p}: {e}") from None
    _check_keys(data, TOP_KEYS, str(p), text)
    _check_keys(data.get("zenoh", {}), ZENOH_KEYS, str(p), text)
    base = p.parent
    try:
        robot = check_name(data.get("robot", ""), "robot")
    except ProtocolError as e:
        raise SettingsError(f"{p}: {e}") from None
    z = data.get("zenoh", {})
    endpoint = os.environ.get("AGM_ZENOH_ENDPOINT") or z.get("endpoint", DEFAULT_ENDPOINT)
    state_dir = Path(os.environ.get("AGM_STATE_DIR") or base / data.get("state_dir", f"state/{robot}"))
    comps: list[dict[str, Any]] = []
    for i, c in enumerate(data.get("component", [])):
        at = f"{p}: component[{i}]"
        if not isinstance(c, dict) or "name" not in c or "role" not in c:
            raise SettingsError(f"{at}: needs 'name' and 'role'")
        _check_keys(c, COMPONENT_KEYS, f"{p}", text, open_=c["role"] == "agent")
        if c["role"] not in ROLES:
            raise SettingsError(f"{at}.role: {c['role']!r} is not one of {', '.join(ROLES)}")
        try:
            check_name(c["name"], "name")
        except ProtocolError as e:
            raise SettingsError(f"{at}: {e}") from None
        c = dict(c)
        for k in PATH_KEYS:
            if k in c:
                c[k] = str((base / c[k]).resolve())
        comps.append(c)
    names = [c["name"] for c in comps]
    if len(set(names)) != len(names):
        raise SettingsError(f"{p}: component names must be unique")
    listen = os.environ.get("AGM_ZENOH_LISTEN") or z.get("listen")
    secrets = os.environ.get("AGM_SECRETS_DIR") or (str(base / z["secrets_dir"]) if z.get("secrets_dir") else None)
    acl = z.get("access_control")
    return Settings(p, robot, state_dir.resolve(), endpoint, z.get("mode", "client"), comps, listen,
                    Path(secrets).resolve() if secrets else None, (base / acl).resolve() if acl else None)
