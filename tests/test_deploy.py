"""compose.yaml and the Dockerfile start the same stack as ``agm up configs/mug-sim.toml``.

These tests read the files (tests/test_compose.py runs them under a real engine): every
component of the settings file is a compose service with the same role, the same command the
launcher would run (``python`` in the image for the launcher's interpreter) and the same restart
policy, a healthcheck on its own liveliness, and the deployment promises of the README hold (the
router on the private network only, the live view on 127.0.0.1, the journal on a named volume).
"""

from __future__ import annotations

import sys

import pytest
from harness import ROOT

from agm.runtime.launcher import Launcher
from agm.runtime.settings import load_settings

yaml = pytest.importorskip("yaml")

SETTINGS = "configs/mug-sim.toml"
MOUNTS = ["./configs:/app/configs:ro", "./grammars:/app/grammars:ro"]


@pytest.fixture(scope="module")
def compose():
    return yaml.safe_load((ROOT / "compose.yaml").read_text())


def test_compose_names_every_component_with_the_launchers_command(compose, monkeypatch):
    for var in ("AGM_ZENOH_ENDPOINT", "AGM_STATE_DIR", "AGM_ZENOH_LISTEN", "AGM_SECRETS_DIR"):
        monkeypatch.delenv(var, raising=False)
    st = load_settings(ROOT / SETTINGS)
    launcher = Launcher(st)
    services = compose["services"]
    assert set(services) == {c["name"] for c in st.components}
    for comp in st.components:
        svc = services[comp["name"]]
        want = launcher.command(comp)
        assert want[0] == sys.executable
        want = ["python"] + [SETTINGS if a == str(st.path) else a for a in want[1:]]
        assert svc["command"] == want, comp["name"]
        assert svc["labels"] == {"agm.component": comp["name"], "agm.role": comp["role"]}
        assert svc["restart"] == comp.get("restart", "on-failure"), comp["name"]
        assert svc["working_dir"] == "/app" and svc["networks"][0] == "agm"
        env = svc["environment"]
        assert env["AGM_ZENOH_ENDPOINT"] == "tcp/router:7447" and env["AGM_STATE_DIR"] == "/state"
        # healthy = its liveliness token is on the router
        assert svc["healthcheck"]["test"] == ["CMD", "agm", "status", "-c", SETTINGS, "--alive", comp["name"]]
        if comp["role"] != "router":
            assert svc["depends_on"] == {"router": {"condition": "service_healthy"}}, comp["name"]


def test_compose_router_private_web_view_on_loopback_and_state_volume(compose):
    s = compose["services"]
    assert "ports" not in s["router"], "the router must not be published on the host"
    assert s["router"]["environment"]["AGM_ZENOH_LISTEN"] == "tcp/0.0.0.0:7447"
    assert compose["networks"]["agm"]["internal"] is True
    published = {k: v["ports"] for k, v in s.items() if "ports" in v}
    assert published == {"webview": ["127.0.0.1:${AGM_WEBVIEW_PORT:-8080}:8080"]}
    assert s["webview"]["networks"] == ["agm", "published"]
    assert all(v["networks"] == ["agm"] for k, v in s.items() if k != "webview")
    assert s["executive"]["volumes"] == ["agm-state:/state", *MOUNTS] and "agm-state" in compose["volumes"]
    assert all(v["volumes"] == MOUNTS for k, v in s.items() if k != "executive")


def test_dockerfile_layers_and_a_non_root_user():
    lines = [l.strip() for l in (ROOT / "Dockerfile").read_text().splitlines()
             if l.strip() and not l.startswith("#")]
    text = "\n".join(lines)
    assert lines[0] == "ARG BASE=debian:bookworm-slim" and "FROM ${BASE} AS system" in lines
    # open3d loads libGL and libEGL; SAPIEN renders with bookworm-backports' Mesa
    for pkg in ("libgl1", "libegl1", "libusb-1.0-0", "graphviz", "-t bookworm-backports mesa-vulkan-drivers"):
        assert pkg in text, pkg
    # the dependency layer sees the requirements list only; the code layer installs without dependencies
    assert "COPY --from=requirements /req/requirements.txt /deps/" in lines
    assert "COPY --from=deps /opt/agm /opt/agm" in lines
    assert "pip install --no-deps --no-index --no-build-isolation /src" in text
    user = [l for l in lines if l.startswith("USER ")]
    assert user and user[-1] != "USER root"
    for d in ("agm", "services", "sim", "grammars", "configs"):
        assert f"COPY {d} /src/{d}" in lines, d


def test_router_listen_override_is_what_the_router_binds(monkeypatch):
    """In a container the router binds AGM_ZENOH_LISTEN; everyone else connects to the endpoint."""
    from agm.runtime.service import spec_for
    monkeypatch.setenv("AGM_ZENOH_ENDPOINT", "tcp/router:7447")
    monkeypatch.setenv("AGM_ZENOH_LISTEN", "tcp/0.0.0.0:7447")
    st = load_settings(ROOT / SETTINGS)
    assert spec_for(st, st.component("router"))["listen"] == ["tcp/0.0.0.0:7447"]
    assert spec_for(st, st.component("unknown"))["connect"] == ["tcp/router:7447"]
