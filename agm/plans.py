"""Plans as text: the original AGM ``.plan`` format, one step a line.

    rule@{'var': 'id', ...}
    *hierarchicalRule@{...}

A leading ``*`` marks a hierarchical step.  Blank lines and ``#`` comments
are ignored.
"""

from __future__ import annotations

import ast
import os
from pathlib import Path

from .rewrite import Step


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


def load_plan(path: str | os.PathLike) -> list[Step]:
    p = Path(path)
    try:
        return parse_plan(p.read_text(encoding="utf-8", errors="replace"), str(p))
    except OSError as e:
        raise PlanFileError(f"{p}: cannot read plan file: {e.strerror}") from None
