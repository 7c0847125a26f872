"""The executive's durable state: an append-only JSON-lines journal plus a
periodic snapshot, in one state directory.

A record holds what one change did, so that what is written (and fsynced)
per change is the size of the change, not of the model and mission: a
proposal's record holds its ``change`` (``model_change``: the symbols and
links added or altered, whole, those removed, and the new version; its
``detail`` says which agent proposed it, on which version, and the rules that
explained it), a mission
record only the new ``mission``; the first record of a fresh state, and every
snapshot, hold the whole state (``model`` and ``mission``).  Recovery starts
from the snapshot (or that first record) and applies the records after it in
order; each applies exactly once (``seq`` says which come after).  ``append``
returns only after the line is on disk (fsync).  ``write`` writes a record
without the fsync: it is durable after the next ``sync()``, one fsync for
every record written since the last (the executive's group commit: it writes
a batch of accepted proposals, syncs once, and only then replies to any of
them), so an acknowledged change is never lost.  A torn last line (a crash
mid-write, whose change was therefore never acknowledged) is dropped with a
warning; damage anywhere else is an error, never silently skipped.

Attribute updates are journaled as *deltas* (``append_delta``: the changed
attributes only, no fsync), made durable by ``sync()`` the same way (the
executive syncs once per batch, before it republishes the batch); a record
written with ``append`` syncs everything written before it.  The executive
snapshots after ``checkpoint_every`` deltas (``sync`` with ``checkpoint``), so
recovery never replays many.

A write or fsync that fails (a full disk) cuts the journal back to the last
durable record: every record written since that was not synced is gone, and
the caller, which acknowledged none of them, reloads its state with
``recover()``.

Every ``snapshot_every`` records of proposals and missions the state is
written to ``snapshot.json`` (atomically: temporary file, fsync, rename), the
journal is closed as the segment ``journal-<seq>.jsonl`` (history only, never
read by recovery) and a new journal starts.  The newest ``keep_segments``
segments are kept, older ones deleted, so the state directory stays bounded:
one snapshot, one journal of at most ``snapshot_every`` changes and
``checkpoint_every`` deltas, and ``keep_segments`` segments like it.
"""

from __future__ import annotations

import json
import logging
import os
import time
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from ..model import Link, ModelError, Symbol, WorldModel
from .lock import Locked, hold

log = logging.getLogger("agm.journal")

State = Callable[[], dict[str, Any]]   # the whole state, {"model": ..., "mission": ...}, for a snapshot


class JournalError(RuntimeError):
    """The state directory is damaged in a way recovery must not guess about."""


class Journal:
    def __init__(self, state_dir: str | os.PathLike[str], snapshot_every: int = 200, keep_segments: int = 8):
        self.dir = Path(state_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self._lock: IO[str] | None = None   # the writer's: taken by recover() or the first write
        self._size = 0                      # bytes written to the journal file
        self._durable = 0                   # ... of which fsynced
        self.journal_path = self.dir / "journal.jsonl"
        self.snapshot_path = self.dir / "snapshot.json"
        self.snapshot_every = max(1, snapshot_every)
        self.keep_segments = max(0, keep_segments)
        self.seq = 0
        self._since_snapshot = 0
        self._fh: IO[bytes] | None = None
        self.pending = 0                 # records written but not yet synced
        self.deltas_since_full = 0
        self._last: dict[str, Any] = {}  # the last record written

    # -- recovery ----------------------------------------------------------------
    def _own(self) -> None:
        """Become the journal's one writer (until close() or the process ends)."""
        if self._lock is None:
            try:
                self._lock = hold(self.dir / "journal.lock", f"journal {self.dir}")
            except Locked as e:
                raise JournalError(f"{e}: a second executive on the same state") from None

    def recover(self) -> dict[str, Any] | None:
        """The last durable record, or None for a fresh state directory.  Makes this
        Journal the directory's writer: a second live one is a JournalError."""
        self._own()
        # model: the last record's, while deltas are merged into it
        last: dict[str, Any] | None = None
        model: WorldModel | None = None
        if self.snapshot_path.exists():
            try:
                last = _checked(json.loads(self.snapshot_path.read_text(encoding="utf-8")), str(self.snapshot_path))
            except (OSError, json.JSONDecodeError) as e:
                raise JournalError(f"{self.snapshot_path}: unreadable snapshot: {e}") from None
        else:
            segments = sorted(self.dir.glob("journal-*.jsonl"))
            if segments and not self.journal_path.exists():
                # history without a snapshot or a journal: never silently start over at v0
                raise JournalError(f"{self.dir}: {len(segments)} journal segments but no snapshot.json or "
                                   f"journal.jsonl: the state was damaged or removed; restore it, or move the "
                                   f"segments away to start afresh")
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
                where = f"{self.journal_path}:{n}"
                try:
                    rec = _checked(json.loads(raw), where)
                except json.JSONDecodeError as e:
                    raise JournalError(f"{where}: damaged record: {e.msg}") from None
                if last is None or rec["seq"] > last["seq"]:
                    if last is not None and rec["seq"] != last["seq"] + 1:
                        raise JournalError(f"{where}: record {rec['seq']} follows {last['seq']}")
                    if "model" in rec:          # the whole state
                        last, model = rec, None
                        continue
                    if last is None:
                        raise JournalError(f"{where}: a change with no state before it")
                    if "delta" in rec or "change" in rec:
                        if model is None:       # changes in a row apply to one WorldModel
                            model = WorldModel.from_dict(last["model"], where=where)
                        if "delta" in rec:
                            _merge(model, rec["delta"], where)
                        else:
                            _patch(model, rec["change"], where)
                    last = {**last, "seq": rec["seq"], "time": rec["time"], "kind": rec["kind"],
                            "detail": rec["detail"], "mission": rec.get("mission", last["mission"])}
        if last is not None:
            self.seq = last["seq"]
            if model is not None:
                last["model"] = model.to_dict()
        return last

    def _rewrite_without_tail(self, size: int) -> None:
        with open(self.journal_path, "r+b") as f:
            f.truncate(size)
            f.flush()
            os.fsync(f.fileno())

    # -- writing -----------------------------------------------------------------
    def _write(self, rec: dict[str, Any]) -> None:
        if self._fh is None:
            self._own()
            self._fh = open(self.journal_path, "ab")
            self._size = self._durable = self._fh.tell()
        data = _sealed(rec) + b"\n"
        try:
            self._fh.write(data)
            self._fh.flush()
        except OSError:
            self._undo(self._durable)  # no half record stays behind (a full disk, a size limit), nor one unsynced
            raise
        self._size += len(data)
        self.pending += 1
        self._last = rec

    def _undo(self, size: int) -> None:
        """Cut the journal back to ``size`` bytes (the end of the last durable record)
        after a failed write or fsync; the records after it were never acknowledged.
        seq follows."""
        if self._fh is not None:
            try:
                self._fh.close()
            except OSError:
                pass                   # the buffer that failed to flush is dropped
            self._fh = None
        os.truncate(self.journal_path, size)
        self.pending = 0
        self.seq = 0
        self.recover()                 # sets seq to the last record's

    def append(self, kind: str, body: dict[str, Any], full: State | None = None, **detail: Any) -> dict[str, Any]:
        """Write one record durably (with every record written before it): ``write``,
        then ``sync``.  ``full()`` gives the whole state when a snapshot is due.  On
        OSError (a full disk) the journal is cut back to its last durable record and
        the error is raised: the caller acknowledges nothing and reloads its state
        with ``recover()``."""
        rec = self.write(kind, body, **detail)
        self.sync(full=(lambda: rec) if "model" in rec else full)
        return rec

    def write(self, kind: str, body: dict[str, Any], **detail: Any) -> dict[str, Any]:
        """Write one record, durable only after the next ``sync()``.  ``body`` holds the
        whole state ('model' and 'mission'), or what changed: a 'change'
        (``model_change``) and/or a new 'mission'.  On OSError the journal is cut back
        to its last durable record (every record not yet synced goes with it) and the
        error is raised."""
        self.seq += 1
        rec = {"seq": self.seq, "time": time.time(), "kind": kind, **body, "detail": detail}
        self._write(rec)
        self._since_snapshot += 1
        return rec

    def _try_snapshot(self, rec: dict[str, Any]) -> None:
        state = {k: rec[k] for k in ("seq", "time", "kind", "model", "mission", "detail")}
        try:
            self.snapshot(state)
        except OSError as e:        # the records themselves are durable; snapshot again next time
            log.warning("%s: snapshot failed (%s); the journal keeps growing until one succeeds",
                        self.dir, e.strerror)

    def append_delta(self, kind: str, delta: dict[str, Any], **detail: Any) -> dict[str, Any]:
        """Write an attribute delta ``{symbols: [{id, attributes}], links:
        [{src, dst, label, attributes}]}``; durable only after ``sync()``."""
        self.seq += 1
        rec = {"seq": self.seq, "time": time.time(), "kind": kind, "delta": delta, "detail": detail}
        self._write(rec)
        self.deltas_since_full += 1
        return rec

    def sync(self, full: State | None = None, checkpoint: bool = False) -> None:
        """Make every record written so far durable (one fsync); then, given the whole
        state ``full()``, snapshot it when one is due: after ``snapshot_every``
        records of changes, or when ``checkpoint`` says so (the executive does after
        many deltas).  On OSError the journal is cut back to what was durable before,
        every record since gone, and the error raised."""
        if self._fh is None or not self.pending:
            return
        try:
            self._fh.flush()
            os.fsync(self._fh.fileno())
        except OSError:
            self._undo(self._durable)
            raise
        self.pending = 0
        self._durable = self._size
        if full is not None and (checkpoint or self._since_snapshot >= self.snapshot_every):
            last = {"kind": "checkpoint", "detail": {}} if checkpoint else self._last
            self._try_snapshot({"seq": self.seq, "time": time.time(), "kind": last["kind"],
                                "detail": last["detail"], **full()})

    def snapshot(self, rec: dict[str, Any]) -> None:
        tmp = self.snapshot_path.with_suffix(".json.tmp")
        try:
            with open(tmp, "wb") as f:
                f.write(_sealed(rec))
                f.flush()
                os.fsync(f.fileno())
        except OSError:
            tmp.unlink(missing_ok=True)
            raise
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
        for old in self.segments()[:-self.keep_segments or None]:
            old.unlink(missing_ok=True)     # history beyond keep_segments: disk use stays bounded
        self._since_snapshot = 0
        self.deltas_since_full = 0
        log.info("snapshot at record %d (model v%d)", rec["seq"], rec["model"]["version"])

    def segments(self) -> list[Path]:
        """The closed segments, oldest first."""
        return sorted(self.dir.glob("journal-*.jsonl"), key=lambda p: (len(p.name), p.name))  # seq past 8 digits

    def history(self) -> list[dict[str, Any]]:
        """Every record still on disk, oldest first (the closed segments kept, then
        the current journal), as written: the audit trail."""
        out: list[dict[str, Any]] = []
        for path in self.segments() + [self.journal_path]:
            if path.exists():
                out += [_checked(json.loads(line), f"{path}:{n}")
                        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1) if line.strip()]
        return out

    def close(self) -> None:
        self.sync()
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        if self._lock is not None:
            self._lock.close()      # releases the writer's lock
            self._lock = None


def model_change(old: WorldModel, new: WorldModel) -> dict[str, Any]:
    """What turns ``old`` into ``new``, as a journal record holds it: the symbols and
    links added or altered (whole: type and every attribute), the symbols and links
    removed, and the new version.  Its size is the change's, not the model's."""
    def sym(s: Symbol) -> dict[str, Any]:
        return {"id": s.id, "type": s.type, "attributes": dict(s.attributes)}

    def link(l: Link) -> dict[str, Any]:
        return {"src": l.src, "dst": l.dst, "label": l.label, "attributes": dict(l.attributes)}

    return {"version": new.version,
            "symbols": [sym(s) for i, s in sorted(new.symbols.items())
                        if (o := old.symbols.get(i)) is None or o.type != s.type or o.attributes != s.attributes],
            "removed": sorted(old.symbols.keys() - new.symbols.keys()),
            "links": [link(l) for k, l in sorted(new.links.items())
                      if (ol := old.links.get(k)) is None or ol.attributes != l.attributes],
            "unlinked": [list(k) for k in sorted(old.links.keys() - new.links.keys())]}


def _patch(model: WorldModel, change: dict[str, Any], where: str) -> None:
    """Apply a ``model_change`` in place."""
    try:
        for sid in change["removed"]:
            model.remove_symbol(sid)                         # its links go with it
        for src, dst, label in change["unlinked"]:
            model.links.pop((src, dst, label), None)         # gone already with a removed end
        for s in change["symbols"]:
            model.symbols.pop(s["id"], None)                 # altered: replaced whole
            model.add_symbol(s["id"], s["type"], s["attributes"])
        for l in change["links"]:
            model.links.pop((l["src"], l["dst"], l["label"]), None)
            model.add_link(l["src"], l["dst"], l["label"], l["attributes"])
        model.version = change["version"]
    except (KeyError, TypeError, ValueError) as e:           # ModelError is a ValueError
        raise JournalError(f"{where}: the change does not apply to the state before it: "
                           f"{type(e).__name__}: {e}") from None


def apply_delta(model: dict[str, Any], delta: dict[str, Any]) -> dict[str, Any]:
    """A model dict with an attribute delta merged in (a new dict; the input is untouched)."""
    m = WorldModel.from_dict(model, where="journal")
    _merge(m, delta, "delta")
    return m.to_dict()


def _merge(model: WorldModel, delta: dict[str, Any], where: str) -> None:
    try:
        model.merge_attributes({d["id"]: d["attributes"] for d in delta.get("symbols", [])},
                               {(d["src"], d["dst"], d["label"]): d["attributes"] for d in delta.get("links", [])})
    except ModelError as e:
        raise JournalError(f"{where}: the delta names what the model lacks: {e}") from None


def _sealed(rec: dict[str, Any]) -> bytes:
    """A record as one JSON line with the CRC-32 of the rest (``crc``), so that a flipped
    digit on disk is found on recovery instead of resuming at a wrong version."""
    body = json.dumps(rec, separators=(",", ":"))
    return (body[:-1] + f',"crc":{zlib.crc32(body.encode())}}}').encode()


def _checked(rec: Any, where: str) -> dict[str, Any]:
    if not isinstance(rec, dict):
        raise JournalError(f"{where}: damaged record: not a JSON object")
    crc = rec.pop("crc", None)
    if crc is not None and zlib.crc32(json.dumps(rec, separators=(",", ":")).encode()) != crc:
        raise JournalError(f"{where}: damaged record: its checksum does not match (changed on disk)")
    return rec


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
