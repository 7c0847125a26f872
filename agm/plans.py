"""Plans: a step (``Step``), the outcome of a planning request (``PlanResult``, whoever
planned: the native search, Fast Downward, or a planner service over the wire), and plans
as text, the original AGM ``.plan`` format, one step a line:

    rule@{'var': 'id', ...}
    *hierarchicalRule@{...}

A leading ``*`` marks a hierarchical step.  Blank lines and ``#`` comments
are ignored.
"""

from __future__ import annotations

import ast
import os
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Step:
    """One rule application: the rule and the symbol of each of its variables
    (created variables included, with the ids they get)."""

    rule: str
    params: dict[str, int] = field(hash=False, compare=True)
    hierarchical: bool = False
    parent: str | None = None  # the hierarchical rule this step decomposes, if any

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"rule": self.rule, "params": dict(self.params)}
        if self.hierarchical:
            d["hierarchical"] = True
        if self.parent:
            d["parent"] = self.parent
        return d

    def __str__(self) -> str:
        inner = ", ".join(f"'{k}': '{v}'" for k, v in sorted(self.params.items()))
        return f"{'*' if self.hierarchical else ''}{self.rule}@{{{inner}}}"


class Status(StrEnum):
    """How a planning request ended (the value is what the wire carries)."""
    SOLVED = "solved"
    UNSOLVABLE = "unsolvable"          # the search space was exhausted: a proof
    TIMEOUT = "timeout"
    BOUND = "bound reached"            # no plan within the growth bound (max_new_symbols); not a proof
    CANCELLED = "cancelled"
    UNSUPPORTED = "unsupported"        # the backend cannot express the grammar (Fast Downward)
    ERROR = "error"                    # the request was bad (a planner service's reply)


@dataclass
class PlanResult:
    """The outcome of one planning request.  Backends and the wire add fields
    (``agm.fastdownward.FDResult``, ``agm.runtime.protocol.PlanMsg``)."""

    status: Status
    steps: list[Step] = field(default_factory=list)
    cost: float = 0.0
    seconds: float = 0.0
    expanded: int = 0
    generated: int = 0
    message: str = ""

    @property
    def solved(self) -> bool:
        return self.status is Status.SOLVED

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status.value, "plan": [s.to_dict() for s in self.steps], "cost": self.cost,
                "seconds": self.seconds, "expanded": self.expanded, "message": self.message}



class PlanFileError(ValueError):
    pass


def parse_plan(text: str, source: str = "<string>") -> list[Step]:
    steps = []
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        hierarchical = line.startswith("*")
        line = line.lstrip("*").strip()
        name, sep, params = line.partition("@")
        if not sep or not name.strip():
            raise PlanFileError(f"{source}:{n}: expected rule@{{'var': 'id', ...}}, found {raw.strip()!r}")
        try:
            d = ast.literal_eval(params.strip())
            if not isinstance(d, dict):
                raise ValueError
            bound = {str(k): int(v) for k, v in d.items()}
        except (ValueError, SyntaxError, TypeError):
            raise PlanFileError(f"{source}:{n}: parameters of '{name.strip()}' are not a "
                                f"{{'var': 'id'}} mapping of integer ids") from None
        steps.append(Step(name.strip(), bound, hierarchical))
    return steps


def format_plan(steps: list[Step]) -> str:
    return "".join(f"{s}\n" for s in steps)


def load_plan(path: str | os.PathLike[str]) -> list[Step]:
    p = Path(path)
    try:
        return parse_plan(p.read_text(encoding="utf-8", errors="replace"), str(p))
    except OSError as e:
        raise PlanFileError(f"{p}: cannot read plan file: {e.strerror}") from None
