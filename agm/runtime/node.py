"""A component's Zenoh session: puts and replies always carry the protocol's
encoding, queries return decoded-enough replies, and everything declared is
closed on exit (an undeclared callback subscriber hangs interpreter shutdown).
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, Self, TypeVar

import zenoh

from .config import zenoh_config
from .protocol import ENCODING, MALFORMED, Keys, ProtocolError, encode_error

log = logging.getLogger("agm.node")


class Declared(Protocol):
    """What ``Node.keep`` holds: a zenoh token, subscriber or queryable."""

    def undeclare(self) -> object: ...


_D = TypeVar("_D", bound=Declared)


@dataclass
class Answer:
    key: str
    payload: bytes
    ok: bool          # False: an error reply (reply_err)
    encoding: str


class Node:
    def __init__(self, robot: str, spec: dict[str, Any], role: str, name: str, token: bool = True):
        self.keys = Keys(robot)
        self.role, self.name = role, name
        self.session = zenoh.open(zenoh_config(spec))
        self._declared: list[Declared] = []
        self.encoding = zenoh.Encoding(ENCODING)
        self._announced = False
        if token:
            self.announce()

    def announce(self) -> None:
        """Declare this component's liveliness token (once).  A service that
        others query declares it after its queryables, so that whoever sees it
        alive can ask at once."""
        if not self._announced:
            self._announced = True
            self.keep(self.session.liveliness().declare_token(self.keys.alive(self.role, self.name)))

    def keep(self, entity: _D) -> _D:
        self._declared.append(entity)
        return entity

    # -- publish / subscribe ---------------------------------------------------
    def put(self, key: str, payload: bytes) -> None:
        # BLOCK, not zenoh's default DROP: under load a dropped model, plan or attribute
        # update is lost for good (nothing resends it); blocking only slows the sender.
        self.session.put(key, payload, encoding=self.encoding, congestion_control=zenoh.CongestionControl.BLOCK)

    def subscribe(self, key: str, callback: Callable[[zenoh.Sample], object]) -> None:
        def safe(sample: zenoh.Sample) -> None:
            try:
                callback(sample)
            except ProtocolError as e:
                log.warning("%s: dropped a bad sample on %s: %s", self.name, sample.key_expr, e)
            except Exception:
                log.exception("%s: subscriber on %s failed", self.name, key)
        self.keep(self.session.declare_subscriber(key, safe))

    def queryable(self, key: str, callback: Callable[[zenoh.Query], object]) -> None:
        def safe(query: zenoh.Query) -> None:
            try:
                callback(query)
            except Exception as e:
                log.exception("%s: queryable on %s failed", self.name, key)
                try:
                    query.reply_err(f"internal error: {e}".encode(), encoding=zenoh.Encoding.TEXT_PLAIN)
                except Exception:  # noqa: BLE001
                    pass
        self.keep(self.session.declare_queryable(key, safe))

    def reply(self, query: zenoh.Query, key: str, payload: bytes) -> None:
        query.reply(key, payload, encoding=self.encoding)

    def reply_err(self, query: zenoh.Query, payload: bytes) -> None:
        query.reply_err(payload, encoding=self.encoding)

    # -- queries ---------------------------------------------------------------
    def get(self, selector: str, payload: bytes | None = None, timeout: float = 2.0,
            every_reply: bool = False) -> list[Answer]:
        """All answers; ``every_reply`` keeps replies on the same key apart
        (e.g. one from each of several planner services) instead of
        consolidating them into the latest."""
        kw: dict[str, Any] = {"timeout": timeout}  # keyword arguments of Session.get
        if every_reply:
            kw["consolidation"] = zenoh.ConsolidationMode.NONE
        if payload is not None:
            kw.update(payload=payload, encoding=self.encoding)
        out: list[Answer] = []
        for rep in self.session.get(selector, **kw):
            if rep.ok is not None:
                s = rep.ok
                out.append(Answer(str(s.key_expr), s.payload.to_bytes(), True, str(s.encoding)))
            else:
                e = rep.err
                assert e is not None  # a reply is ok or err
                out.append(Answer(selector, e.payload.to_bytes(), False, str(e.encoding)))
        return out

    def get_one(self, selector: str, payload: bytes | None = None, timeout: float = 2.0) -> Answer | None:
        """The first answer: replies are not consolidated (each arrives at
        once) and the query is not waited to its end."""
        kw: dict[str, Any] = {"timeout": timeout, "consolidation": zenoh.ConsolidationMode.NONE}  # of Session.get
        if payload is not None:
            kw.update(payload=payload, encoding=self.encoding)
        for rep in self.session.get(selector, **kw):
            if rep.ok is not None:
                s = rep.ok
                return Answer(str(s.key_expr), s.payload.to_bytes(), True, str(s.encoding))
            e = rep.err
            assert e is not None  # a reply is ok or err
            return Answer(selector, e.payload.to_bytes(), False, str(e.encoding))
        return None

    def alive(self, selector: str | None = None, timeout: float = 1.0) -> list[str]:
        """Keys of the live liveliness tokens (default: all of this robot's)."""
        replies = self.session.liveliness().get(selector or self.keys.alive_all, timeout=timeout)
        return sorted(str(r.ok.key_expr) for r in replies if r.ok is not None)

    def watch_alive(self, callback: Callable[[str, bool], object], selector: str | None = None) -> None:
        """callback(key, alive: bool) for each token appearing or vanishing, the
        present ones included."""
        def on(sample: zenoh.Sample) -> None:
            callback(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)
        self.keep(self.session.liveliness().declare_subscriber(selector or self.keys.alive_all, on,
                                                                history=True))

    def close(self) -> None:
        for e in reversed(self._declared):
            try:
                e.undeclare()
            except Exception:  # noqa: BLE001 - already gone
                pass
        self._declared.clear()
        try:
            self.session.close()  # type: ignore[no-untyped-call]  # zenoh's stub leaves Session.close unannotated
        except Exception:  # noqa: BLE001
            pass

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def query_payload(query: zenoh.Query) -> bytes:
    """A query's body (empty when it has none)."""
    return query.payload.to_bytes() if query.payload is not None else b""


class InOrder:
    """Queries answered one at a time, in arrival order, by the thread that runs
    ``serve``: for a service that owns what must not be shared between threads
    (a renderer), or whose work is CPU-bound.  A handler's ProtocolError is a
    ``malformed`` error reply naming the field; any other failure an ``error``
    reply and a log line.  The service stays up either way."""

    def __init__(self, node: Node, log: logging.Logger):
        self.node, self.log = node, log
        # (key, what, handler, query, payload), as ``queryable`` received them
        self.jobs: queue.Queue[tuple[str, str, Callable[[zenoh.Query, bytes], None], zenoh.Query, bytes]] = \
            queue.Queue()

    def queryable(self, key: str, handler: Callable[[zenoh.Query, bytes], None], what: str | None = None) -> None:
        """``handler(query, payload)`` runs in ``serve``'s thread; it replies itself.
        ``what`` names a bad payload in the log (default: "<last key chunk> request")."""
        what = what or f"{key.rsplit('/', 1)[-1]} request"
        self.node.queryable(key, lambda q: self.jobs.put((key, what, handler, q, query_payload(q))))

    def serve(self, stop: threading.Event, tick: Callable[[], float] | None = None) -> None:
        """Until ``stop``; ``tick()`` (if given) runs between queries and returns the
        seconds until it wants to run again."""
        wait = 0.2
        while not stop.is_set():
            if tick is not None:
                wait = min(0.2, max(0.0, tick()))
            try:
                key, what, handler, q, payload = self.jobs.get(timeout=wait)
            except queue.Empty:
                continue
            try:
                handler(q, payload)
            except ProtocolError as e:
                self.log.warning("bad %s: %s", what, e)
                self.node.reply_err(q, encode_error(MALFORMED, str(e)))
            except Exception as e:
                self.log.exception("%s failed", key)
                self.node.reply_err(q, encode_error("error", f"{type(e).__name__}: {e}"))
            finally:
                q.drop()  # type: ignore[no-untyped-call]  # zenoh's stub leaves Query.drop unannotated
