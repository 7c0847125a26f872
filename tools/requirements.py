"""The requirements of the agm-robotics distribution with some of its extras, one a line, as pip
reads them: pyproject.toml's dependencies plus each extra's, with the extras that name
agm-robotics itself (``agm-robotics[runtime]``) expanded.  The Docker image's dependency layer
installs these, and tools/docker-build.sh fills its wheelhouse with them.

    python3 tools/requirements.py pyproject.toml runtime sim

Standard library only (it runs in the image before anything is installed).
"""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path


def requirements(pyproject: Path, extras: list[str]) -> list[str]:
    project = tomllib.loads(pyproject.read_text(encoding="utf-8"))["project"]
    optional = project.get("optional-dependencies", {})
    itself = re.compile(re.escape(project["name"]) + r"\[([^\]]*)\]")
    out = list(project.get("dependencies", []))
    todo, seen = list(extras), set()
    while todo:
        extra = todo.pop(0)
        if extra in seen:
            continue
        if extra not in optional:
            raise SystemExit(f"{pyproject}: no extra {extra!r} (there are: {', '.join(optional)})")
        seen.add(extra)
        for req in optional[extra]:
            m = itself.fullmatch(req.replace(" ", ""))
            if m:
                todo += [e.strip() for e in m.group(1).split(",")]
            else:
                out.append(req)
    return list(dict.fromkeys(out))


if __name__ == "__main__":
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    print("\n".join(requirements(Path(sys.argv[1]), sys.argv[2:])))
