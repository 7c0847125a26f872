"""The live view against a running stack (router, executive, webview over
loopback Zenoh, started by ``agm up`` through tests/harness.py's Stack), read by
HTTP and by headless Chromium.  The browser test keeps its screenshot in
build/artifacts/webview.png; it is skipped only when chromium, chromedriver
or selenium are missing.
"""

from __future__ import annotations

import json
import os
import shutil
import urllib.error
import urllib.request

import pytest
from harness import GRAMMARS, ROOT, Stack, component, executive, free_port

from agm.aggl import load_grammar
from agm.rewrite import Engine, Step, apply_to_model

pytest.importorskip("zenoh")

CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
ARTIFACTS = ROOT / "build" / "artifacts"


def http(url: str, timeout: float = 3.0) -> tuple[int, str, bytes]:
    try:
        with urllib.request.urlopen(url, timeout=timeout) as r:
            return r.status, r.headers.get("Content-Type", ""), r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.headers.get("Content-Type", ""), e.read()


def state(url: str) -> dict | None:
    try:
        return json.loads(http(url + "/state.json", 1.0)[2])
    except (OSError, ValueError):
        return None


@pytest.fixture(scope="module")
def view_stack(tmp_path_factory):
    port = free_port()
    with Stack(tmp_path_factory.mktemp("webview"), "viewbot",
               [executive(planner_timeout=0.5), component("webview", "webview", port=port)]) as st:
        st.url = f"http://127.0.0.1:{port}"
        st.wait(lambda: (s := state(st.url)) and s["version"] == 0 and s["plan"], 40,
                "the live view to show model v0 and its plan")
        yield st


def propose(st: Stack, model, base_version: int):
    return st.propose(model, base_version, agent="tester")


def next_model(st: Stack, rule: str, params: dict, version: int):
    """The executive's model at ``version`` (it answers with a new model just
    after its reply), and that model after one rule application."""
    m = st.wait(lambda: (m := st.model()) is not None and m.version == version and m, 10, f"model v{version}")
    return m, apply_to_model(Engine.for_grammar(load_grammar(GRAMMARS / "mug.aggl")), m, Step(rule, params))


def test_http_state_svg_and_event_stream(view_stack):
    url = view_stack.url
    code, ctype, body = http(url + "/")
    assert code == 200 and ctype.startswith("text/html") and b"EventSource" in body
    assert b"http://" not in body and b"https://" not in body  # nothing fetched from elsewhere
    s = state(url)
    assert s["robot"] == "viewbot" and s["model"]["version"] == s["version"]
    assert {(c["role"], c["name"]) for c in s["alive"]} >= {("executive", "executive"), ("webview", "webview")}
    assert s["plan"]["steps"][0]["rule"] == "modelYaw"
    assert any(e["event"] == "plan" for e in s["events"]) or s["events"] == []  # events since the view started
    code, ctype, svg = http(url + "/model.svg")
    assert code == 200 and ctype == "image/svg+xml"
    assert b"<svg" in svg and b"robot" in svg and b'id="s1"' in svg
    with urllib.request.urlopen(url + "/events", timeout=5) as r:
        assert r.headers["Content-Type"] == "text/event-stream"
        lines = [r.readline() for _ in range(2)]
    assert lines[0].startswith(b"id: ") and lines[1].startswith(b"data: ")
    assert json.loads(lines[1][6:])["robot"] == "viewbot"
    assert http(url + "/nowhere")[0] == 404


@pytest.fixture(scope="module")
def browser():
    pytest.importorskip("selenium.webdriver", reason="selenium is not installed")
    for exe in (CHROMIUM, CHROMEDRIVER):
        if not (os.access(exe, os.X_OK) or shutil.which(os.path.basename(exe))):
            pytest.skip(f"{exe} not found (Debian: apt-get install chromium chromium-driver)")
    from tools.screenshot import browser as headless_chromium  # the same browser the README's tool uses
    d = headless_chromium(1400, 1000)
    d.set_page_load_timeout(20)
    try:
        yield d
    finally:
        d.quit()


def test_page_shows_the_model_and_follows_proposals(view_stack, browser):
    from selenium.webdriver.support.ui import WebDriverWait

    st, d = view_stack, browser
    wait = WebDriverWait(d, 20, poll_frequency=0.1)
    js = d.execute_script
    text = lambda sel: js(f"return document.querySelector({json.dumps(sel)}).textContent")  # noqa: E731
    d.get(st.url + "/")
    v0 = st.model().version
    wait.until(lambda _: js("return document.body.dataset.version") == str(v0))
    wait.until(lambda _: "robot" in text("#graph") and "floor" in text("#graph"))  # the SVG, inlined
    rows = js("return [...document.querySelectorAll('#symbols tbody tr')].map(r => r.dataset.id + ':' + "
              "r.querySelector('.type').textContent)")
    assert rows == ["1:robot", "2:floor"]
    assert text("#plan li.next").startswith("modelYaw")
    wait.until(lambda _: {"executive", "webview"} <= set(js(
        "return [...document.querySelectorAll('#agents li')].map(li => li.dataset.name)")))
    js("window.sameDocument = true")  # gone if the page reloads

    base, m1 = next_model(st, "modelYaw", {"r": 1, "f": 2}, v0)
    first = propose(st, m1, base.version)
    assert first.accepted, first
    base, m2 = next_model(st, "lookFirstWall", {"r": 1, "f": 2, "w1": 3, "w2": 4, "w3": 5, "w4": 6}, first.version)
    reply = propose(st, m2, base.version)
    assert reply.accepted, reply
    wait.until(lambda _: js("return document.body.dataset.version") == str(reply.version))
    wait.until(lambda _: "notWall" in text("#graph") and "yaw" in text("#graph"))
    assert js("return document.querySelector('#symbols tr[data-id=\"3\"] .type').textContent") == "notWall"
    wait.until(lambda _: text("#plan li.next").startswith("modelWall"))
    # the next step's symbols are marked in the picture
    wait.until(lambda _: js("return [...document.querySelectorAll('#graph g.node.next')].map(n => n.id)")
               == ["s1", "s3", "s4"])
    assert "accepted proposal from tester" in text("#events")

    bad = next_model(st, "modelWall", {"r": 1, "w1": 3, "w2": 4}, reply.version)[0]
    bad.symbols[1].type = "table"
    rejected = propose(st, bad, bad.version)
    assert not rejected.accepted and rejected.code == "invalid" and rejected.reason
    wait.until(lambda _: "rejected proposal from tester (invalid)" in text("#events"))
    assert rejected.reason[:60] in text("#events .rejected .reason")
    assert js("return window.sameDocument === true"), "the page reloaded"
    assert js("return document.body.dataset.version") == str(reply.version)

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    shot = ARTIFACTS / "webview.png"
    assert d.save_screenshot(str(shot))
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
