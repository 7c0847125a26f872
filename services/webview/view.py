"""The live view: what the executive publishes, as a web page.

``LiveView`` follows the wire (read only): ``model``, ``model/attributes``,
``plan`` and ``events``, and the liveliness tokens.  It fetches model, plan
and mission at start and whenever it is behind, so it can join late.
``serve`` answers HTTP with the standard library:

  /            the page (agm_services.webview.page: inline JS and CSS)
  /state.json  {robot, seq, version, model, plan, mission, events, alive}
  /model.svg   the current model drawn by agm.render (needs graphviz's dot)
  /events      Server-Sent Events: the state again after every change

``seq`` counts changes of any kind; the page redraws from each state it gets.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import deque
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

from agm.model import WorldModel
from agm.runtime.node import Node
from agm.runtime.protocol import (
    ProtocolError,
    decode_attributes,
    decode_event,
    decode_mission,
    decode_model,
    decode_plan,
)

log = logging.getLogger("agm.webview")

EVENTS_KEPT = 200
KEEPALIVE = 15.0     # seconds between SSE comments, so that proxies keep the stream open
MIN_INTERVAL = 0.1   # seconds between two states sent to one page


class LiveView:
    def __init__(self, node: Node, refresh_every: float = 1.0):
        self.node, k = node, node.keys
        self.robot = k.robot
        self.model: WorldModel | None = None
        self.plan: dict | None = None
        self.mission: str | None = None
        self.events: deque = deque(maxlen=EVENTS_KEPT)
        self.alive: set[tuple[str, str]] = set()
        self.seq = 0
        self.model_seq = 0            # changes when the model (or its attributes) does
        self.cv = threading.Condition()
        self.stopping = threading.Event()
        self._svg: tuple[int, bytes] | None = None
        node.subscribe(k.model, lambda s: self.on_model(s.payload.to_bytes(), pushed=True))
        node.subscribe(k.model_attributes, lambda s: self.on_attributes(s.payload.to_bytes()))
        node.subscribe(k.plan, lambda s: self.on_plan(s.payload.to_bytes()))
        node.subscribe(k.events, lambda s: self.on_event(s.payload.to_bytes()))
        node.watch_alive(self.on_alive)
        self._refresher = threading.Thread(target=self._refresh_loop, args=(refresh_every,), daemon=True,
                                           name="webview-refresh")
        self._refresher.start()

    # -- what arrives ------------------------------------------------------------
    def _changed(self, model: bool = False) -> None:
        # with self.cv held
        self.seq += 1
        if model:
            self.model_seq = self.seq
        self.cv.notify_all()

    def on_model(self, payload: bytes, pushed: bool = False) -> None:
        m = decode_model(payload)
        with self.cv:
            # A fetched model may lose a race with a newer published one.
            if self.model is None or pushed or m.version >= self.model.version:
                self.model = m
                self._changed(model=True)

    def on_attributes(self, payload: bytes) -> None:
        u = decode_attributes(payload)
        with self.cv:
            if self.model is not None and u.version == self.model.version:
                try:
                    u.apply_to(self.model)
                except ProtocolError:
                    return  # behind: the refresher fetches the model
                self._changed(model=True)

    def on_plan(self, payload: bytes) -> None:
        p = decode_plan(payload).to_dict()
        with self.cv:
            if self.plan is None or p["model_version"] >= self.plan["model_version"]:
                self.plan = p
                self._changed()

    def on_event(self, payload: bytes) -> None:
        e = decode_event(payload).to_dict()
        with self.cv:
            self.events.append(e)
            if e["event"] == "mission_changed":
                self.mission = e["detail"].get("text", self.mission)
            self._changed()

    def on_alive(self, key: str, alive: bool) -> None:
        rn = self.node.keys.parse_alive(key)
        if rn is None:
            return
        with self.cv:
            (self.alive.add if alive else self.alive.discard)(rn)
            self._changed()

    def _refresh_loop(self, every: float) -> None:
        """Fetch what is missing or behind: a late start, a missed sample."""
        k = self.node.keys
        while not self.stopping.wait(every):
            with self.cv:
                m, p, mission = self.model, self.plan, self.mission
            try:
                if m is None or (p is not None and p["model_version"] > m.version):
                    self._fetch(k.model, self.on_model)
                if p is None or (m is not None and p["model_version"] < m.version):
                    self._fetch(k.plan, self.on_plan)
                if mission is None:
                    self._fetch(k.mission, self._on_mission)
            except Exception:
                log.exception("webview: refreshing failed")

    def _fetch(self, key: str, on) -> None:
        a = self.node.get_one(key, timeout=1.0)
        if a is not None and a.ok:
            try:
                on(a.payload)
            except ProtocolError as e:
                log.warning("webview: bad reply on %s: %s", key, e)

    def _on_mission(self, payload: bytes) -> None:
        text = decode_mission(payload)
        with self.cv:
            self.mission = text
            self._changed()

    # -- what is served ------------------------------------------------------------------
    def state(self) -> dict:
        with self.cv:
            return {"robot": self.robot, "seq": self.seq, "model_seq": self.model_seq,
                    "version": self.model.version if self.model else None,
                    "model": self.model.to_dict() if self.model else None, "plan": self.plan,
                    "mission": self.mission, "events": list(self.events),
                    "alive": [{"role": r, "name": n} for r, n in sorted(self.alive)]}

    def wait_change(self, seq: int, timeout: float) -> int:
        with self.cv:
            self.cv.wait_for(lambda: self.seq != seq or self.stopping.is_set(), timeout)
            return self.seq

    def model_svg(self) -> bytes:
        """The current model drawn by dot, cached until the model changes."""
        from agm import render

        with self.cv:
            seq, model = self.model_seq, self.model.copy() if self.model else None
            cached = self._svg
        if cached is not None and cached[0] == seq:
            return cached[1]
        if model is None:
            g = render.new_graph("model", "no model yet")
        else:
            g = render.model_graph(model)
        svg = render.to_bytes(g, "svg")
        with self.cv:
            self._svg = (seq, svg)
        return svg

    def stop(self) -> None:
        self.stopping.set()
        with self.cv:
            self.cv.notify_all()


class _Handler(BaseHTTPRequestHandler):
    view: LiveView
    server_version = "agm-webview"

    def log_message(self, fmt, *args):  # one debug line per request, not stderr noise
        log.debug("%s %s", self.address_string(), fmt % args)

    def _send(self, code: int, ctype: str, body: bytes) -> None:
        self.send_response(code)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def do_GET(self):
        from .page import PAGE

        path = self.path.split("?", 1)[0]
        if path in ("/", "/index.html"):
            self._send(200, "text/html; charset=utf-8", PAGE.encode("utf-8"))
        elif path == "/state.json":
            self._send(200, "application/json", json.dumps(self.view.state()).encode())
        elif path == "/model.svg":
            try:
                svg = self.view.model_svg()
            except Exception as e:
                if e.__class__.__name__ != "RenderError":
                    log.exception("webview: drawing the model failed")
                self._send(503, "text/plain; charset=utf-8", f"cannot draw the model: {e}\n".encode())
            else:
                self._send(200, "image/svg+xml", svg)
        elif path == "/events":
            self._stream()
        else:
            self._send(404, "text/plain; charset=utf-8", b"not found\n")

    def _stream(self) -> None:
        self.send_response(200)
        self.send_header("Content-Type", "text/event-stream")
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        seq, last = -1, time.monotonic()
        v = self.view
        try:
            while not v.stopping.is_set():
                now = v.wait_change(seq, timeout=1.0)
                if now != seq:
                    state = v.state()
                    seq = state["seq"]
                    self.wfile.write(f"id: {seq}\ndata: {json.dumps(state)}\n\n".encode())
                    self.wfile.flush()
                    last = time.monotonic()
                    v.stopping.wait(MIN_INTERVAL)  # a burst of attribute updates is sent as one state
                elif time.monotonic() - last > KEEPALIVE:
                    self.wfile.write(b": keepalive\n\n")
                    self.wfile.flush()
                    last = time.monotonic()
        except (BrokenPipeError, ConnectionResetError):
            pass  # the page went away


def serve(view: LiveView, host: str = "127.0.0.1", port: int = 8080) -> ThreadingHTTPServer:
    """Start the HTTP server on a thread; ``server_address`` has the port bound."""
    handler = type("Handler", (_Handler,), {"view": view})
    server = ThreadingHTTPServer((host, port), handler)
    server.daemon_threads = True
    threading.Thread(target=server.serve_forever, name="webview-http", daemon=True).start()
    return server
