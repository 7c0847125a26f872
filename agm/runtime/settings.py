"""Settings files (TOML, stdlib ``tomllib``): one file describes a robot's stack.

    robot = "mug"
    state_dir = "../state/mug"          # journal, snapshot, launcher pid file
    [zenoh]
    endpoint = "tcp/127.0.0.1:7447"     # the router every other component connects to
    mode = "client"                     # or "peer"
    [[component]]
    name = "executive"
    role = "executive"                  # router | executive | planner | agent
    grammar = "../grammars/mug.aggl"    # paths are relative to the settings file
    ...

Environment overrides (for tests and ad-hoc runs): ``AGM_ZENOH_ENDPOINT``,
``AGM_STATE_DIR``.
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..protocol import ROLES, ProtocolError, check_name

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
    components: list[dict] = field(default_factory=list)

    def component(self, name: str) -> dict:
        for c in self.components:
            if c["name"] == name:
                return c
        raise SettingsError(f"{self.path}: no component named {name!r}")

    @property
    def pid_file(self) -> Path:
        return self.state_dir / "launcher.json"


def load_settings(path: str | os.PathLike) -> Settings:
    p = Path(path).resolve()
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as e:
        raise SettingsError(f"{p}: cannot read settings: {e.strerror}") from None
    except tomllib.TOMLDecodeError as e:
        raise SettingsError(f"{p}: {e}") from None
    base = p.parent
    try:
        robot = check_name(data.get("robot", ""), "robot")
    except ProtocolError as e:
        raise SettingsError(f"{p}: {e}") from None
    z = data.get("zenoh", {})
    endpoint = os.environ.get("AGM_ZENOH_ENDPOINT") or z.get("endpoint", DEFAULT_ENDPOINT)
    state_dir = Path(os.environ.get("AGM_STATE_DIR") or base / data.get("state_dir", f"state/{robot}"))
    comps = []
    for i, c in enumerate(data.get("component", [])):
        at = f"{p}: component[{i}]"
        if not isinstance(c, dict) or "name" not in c or "role" not in c:
            raise SettingsError(f"{at}: needs 'name' and 'role'")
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
    return Settings(p, robot, state_dir.resolve(), endpoint, z.get("mode", "client"), comps)
