"""The cyclic garbage collector, paused while the engine plans or verifies.

A search makes no reference cycles (tests/test_planner.py checks), so reference
counting frees all it drops; but each collection the allocations set off would scan
the objects alive, a big world's included.  In 10,000 symbols a plan takes 0.74-0.82
of the time with the collector paused, the young collection it defers to the end
counted (alternating fresh processes).
"""

from __future__ import annotations

import gc
import threading
from collections.abc import Iterator
from contextlib import contextmanager

_paused = 0             # callers inside ``paused`` (threads may plan at once)
_was_enabled = False    # whether the collector ran before the first of them came in
_lock = threading.Lock()


@contextmanager
def paused() -> Iterator[None]:
    """The collector off while this runs, until the last caller inside leaves; then as
    it was before (on, or off where the program had turned it off)."""
    global _paused, _was_enabled
    with _lock:
        if _paused == 0:
            _was_enabled = gc.isenabled()
            gc.disable()
        _paused += 1
    try:
        yield
    finally:
        with _lock:
            _paused -= 1
            if _paused == 0 and _was_enabled:
                gc.enable()
