"""Where the grammars and settings files that come with AGM are.

In a checkout they are ``grammars/`` and ``configs/`` beside the ``agm`` package; an
installed wheel carries the same two directories as ``agm/share/grammars`` and
``agm/share/configs`` (pyproject.toml's package-dir), so ``agm demo`` and the paper's
grammar work from ``pip install agm-robotics`` as from a checkout.  The settings
files name their grammars relative to themselves (``../grammars/mug-sim.aggl``),
which holds in both layouts.

    python -m agm.resources        # prints the directory holding grammars/ and configs/
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def root() -> Path:
    """The directory that holds ``grammars/`` and ``configs/``."""
    share = _PACKAGE / "share"
    return share if (share / "configs").is_dir() else _PACKAGE.parent


def grammars() -> Path:
    return root() / "grammars"


def configs() -> Path:
    return root() / "configs"


if __name__ == "__main__":
    print(root())
