"""The executive's durable state: an append-only JSON-lines journal plus a
periodic snapshot, in one state directory.

Each record holds the whole state after one change (the model with its
version, the mission text), so recovery is "the last record": nothing is
applied twice by replaying.  ``append`` returns only after the line is on
disk (fsync), and the executive replies to a proposal only after that, so an
accepted proposal is never lost.  A torn last line (a crash mid-write, whose
change was therefore never acknowledged) is dropped with a warning; damage
anywhere else is an error, never silently skipped.

Every ``snapshot_every`` records the state is written to ``snapshot.json``
(atomically: temporary file, fsync, rename), the journal is closed as the
segment ``journal-<seq>.jsonl`` (history only; pruning old segments is left to
the operator) and a new journal starts.
"""

from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path

log = logging.getLogger("agm.journal")


class JournalError(RuntimeError):
    """The state directory is damaged in a way recovery must not guess about."""


class Journal:
    def __init__(self, state_dir: str | os.PathLike, snapshot_every: int = 20):
        self.dir = Path(state_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.journal_path = self.dir / "journal.jsonl"
        self.snapshot_path = self.dir / "snapshot.json"
        self.snapshot_every = max(1, snapshot_every)
        self.seq = 0
        self._since_snapshot = 0
        self._fh = None

    # -- recovery ----------------------------------------------------------------
    def recover(self) -> dict | None:
        """The last durable record, or None for a fresh state directory."""
        last = None
        if self.snapshot_path.exists():
            try:
                last = json.loads(self.snapshot_path.read_text(encoding="utf-8"))
            except (OSError, json.JSONDecodeError) as e:
                raise JournalError(f"{self.snapshot_path}: unreadable snapshot: {e}") from None
        if self.journal_path.exists():
            lines = self.journal_path.read_bytes().split(b"\n")
            torn = lines.pop() if lines and lines[-1] else None  # bytes after the last newline
            if torn:
                log.warning("%s: dropping a torn last record (%d bytes, never acknowledged)",
                            self.journal_path, len(torn))
                self._rewrite_without_tail(sum(len(l) + 1 for l in lines))
            for n, raw in enumerate(lines, 1):
                if not raw.strip():
                    continue
                try:
                    rec = json.loads(raw)
                except json.JSONDecodeError as e:
                    raise JournalError(f"{self.journal_path}:{n}: damaged record: {e.msg}") from None
                if last is None or rec["seq"] > last["seq"]:
                    if last is not None and rec["seq"] != last["seq"] + 1:
                        raise JournalError(f"{self.journal_path}:{n}: record {rec['seq']} follows {last['seq']}")
                    last = rec
        if last is not None:
            self.seq = last["seq"]
        return last

    def _rewrite_without_tail(self, size: int) -> None:
        with open(self.journal_path, "r+b") as f:
            f.truncate(size)
            f.flush()
            os.fsync(f.fileno())

    # -- writing -----------------------------------------------------------------
    def append(self, kind: str, state: dict, **detail) -> dict:
        """Write one record durably; ``state`` holds 'model' and 'mission'."""
        self.seq += 1
        rec = {"seq": self.seq, "time": time.time(), "kind": kind, **state, "detail": detail}
        if self._fh is None:
            self._fh = open(self.journal_path, "ab")
        self._fh.write(json.dumps(rec, separators=(",", ":")).encode() + b"\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._since_snapshot += 1
        if self._since_snapshot >= self.snapshot_every:
            self.snapshot(rec)
        return rec

    def snapshot(self, rec: dict) -> None:
        tmp = self.snapshot_path.with_suffix(".json.tmp")
        with open(tmp, "wb") as f:
            f.write(json.dumps(rec).encode())
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.snapshot_path)
        _fsync_dir(self.dir)
        # The snapshot is durable and covers every record so far: the journal
        # becomes a closed segment (history, never read by recovery) and a new
        # one starts.
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        if self.journal_path.exists():
            os.replace(self.journal_path, self.dir / f"journal-{rec['seq']:08d}.jsonl")
            _fsync_dir(self.dir)
        self._since_snapshot = 0
        log.info("snapshot at record %d (model v%d)", rec["seq"], rec["model"]["version"])

    def history(self) -> list[dict]:
        """Every record still on disk, oldest first (closed segments, then the
        current journal): the audit trail."""
        out = []
        for path in sorted(self.dir.glob("journal-*.jsonl")) + [self.journal_path]:
            if path.exists():
                out += [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
        return out

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
