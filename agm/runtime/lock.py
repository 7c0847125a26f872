"""Exclusive ownership of a state directory: one `agm up` per settings, one executive per journal.

``hold(path)`` takes an advisory ``flock`` on ``path`` (created if need be) and writes this
process's pid into it; the lock lasts as long as the returned handle (the process, even one
killed with -9, since the kernel drops it), so there is nothing stale to clean up.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
from typing import IO


class Locked(RuntimeError):
    """Another live process holds the lock."""


def hold(path: Path, what: str) -> IO[str]:
    path.parent.mkdir(parents=True, exist_ok=True)
    fh = open(path, "a+")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.seek(0)
        holder = fh.read().strip() or "?"
        fh.close()
        raise Locked(f"{what} is in use by pid {holder} ({path})") from None
    fh.seek(0)
    fh.truncate()
    fh.write(f"{os.getpid()}\n")
    fh.flush()
    return fh
