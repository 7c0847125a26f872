"""compose.yaml and the Dockerfile start the same stack as ``agm up configs/mug-sim.toml``.

No Docker engine runs here, so these tests read the files: every component of
the settings file is a compose service with the same role, the same command the
launcher would run (``python`` in the image for the launcher's interpreter) and
the same restart policy, and the deployment pieces the README promises exist.
"""

from __future__ import annotations

import sys

import pytest
from harness import ROOT

from agm.runtime.launcher import Launcher
from agm.runtime.settings import load_settings

yaml = pytest.importorskip("yaml")

SETTINGS = "configs/mug-sim.toml"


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
        assert svc["working_dir"] == "/app" and svc["networks"] == ["agm"]
        env = svc["environment"]
        assert env["AGM_ZENOH_ENDPOINT"] == "tcp/router:7447" and env["AGM_STATE_DIR"] == "/state"
        if comp["role"] != "router":
            assert "router" in svc["depends_on"]


def test_compose_router_port_network_and_state_volume(compose):
    s = compose["services"]
    assert s["router"]["ports"] == ["7447:7447"]
    assert s["router"]["environment"]["AGM_ZENOH_LISTEN"] == "tcp/0.0.0.0:7447"
    assert "agm" in compose["networks"]
    assert s["executive"]["volumes"] == ["agm-state:/state"] and "agm-state" in compose["volumes"]
    assert all("volumes" not in v for k, v in s.items() if k != "executive")


def test_dockerfile_installs_the_project_as_a_non_root_user():
    lines = [l.strip() for l in (ROOT / "Dockerfile").read_text().splitlines()
             if l.strip() and not l.startswith("#")]
    assert lines[0] == "FROM python:3.11-slim-bookworm"   # bookworm-backports has the Mesa SAPIEN needs
    text = "\n".join(lines)
    assert "pip install ." in text and "useradd" in text
    user = [l for l in lines if l.startswith("USER ")]
    assert user and user[-1] != "USER root"
    # what compose runs must be in the image
    for d in ("agm", "services", "sim", "grammars", "configs"):
        assert f"COPY {d} ./{d}" in text


def test_router_listen_override_is_what_the_router_binds(monkeypatch):
    """In a container the router binds AGM_ZENOH_LISTEN; everyone else connects to the endpoint."""
    from agm.runtime.service import spec_for
    monkeypatch.setenv("AGM_ZENOH_ENDPOINT", "tcp/router:7447")
    monkeypatch.setenv("AGM_ZENOH_LISTEN", "tcp/0.0.0.0:7447")
    st = load_settings(ROOT / SETTINGS)
    assert spec_for(st, st.component("router"))["listen"] == ["tcp/0.0.0.0:7447"]
    assert spec_for(st, st.component("unknown"))["connect"] == ["tcp/router:7447"]
