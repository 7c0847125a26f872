"""PDDL names: lower-case (PDDL is case-insensitive), sanitised, unique."""

from __future__ import annotations

import re
from collections.abc import Hashable, Iterable

_UNSAFE = re.compile(r"[^a-z0-9_]")


def sanitise(text: str) -> str:
    return _UNSAFE.sub("_", text.lower())


class Names:
    """One PDDL namespace: lower-case, sanitised, unique names; a clash gets a
    ``_2`` suffix."""

    def __init__(self, reserved: Iterable[str] = ()):
        self.by_key: dict[Hashable, str] = {}
        self.used: set[str] = set(reserved)

    def get(self, key: Hashable, text: str, prefix: str = "", raw: bool = False) -> str:
        """``raw``: ``text`` is already a safe name (internal names, which
        contain '-' and so never clash with sanitised grammar names)."""
        if key in self.by_key:
            return self.by_key[key]
        base = text if raw else (sanitise(text) or "x")
        if not prefix and not base[0].isalpha():
            base = "x" + base
        name, i = prefix + base, 2
        while name in self.used:
            name = f"{prefix}{base}_{i}"
            i += 1
        self.used.add(name)
        self.by_key[key] = name
        return name


def domain_name(grammar_name: str | None) -> str:
    name = sanitise(grammar_name or "").strip("_") or "grammar"
    return name if name[0].isalpha() else "g" + name
