"""The package a user installs: the wheel of this checkout, in a fresh venv with only its core
dependencies (lark, msgpack, networkx, graphviz), plans the paper's mission from the grammars the
wheel carries, ships no generic top-level package, and says which extra a command it cannot run
needs.  Building the wheel fetches setuptools>=77 from the package index (pip's build isolation)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from harness import ROOT

pytestmark = pytest.mark.slow


def _env() -> dict[str, str]:
    """No PYTHONPATH and no AGM_* overrides: only what the venv itself holds is importable."""
    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH" and not k.startswith("AGM_")}


def _run(cmd: list, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], cwd=cwd, env=_env(), capture_output=True, text=True,
                          timeout=timeout)


# What the wheel is built from: a copy, as the Docker image's code layer copies it (setuptools
# builds in the source tree, and a stale build/lib there could slip into the wheel).
SOURCES = ["pyproject.toml", "README.md", "LICENSE", "agm", "services", "sim", "grammars", "configs"]


@pytest.fixture(scope="module")
def wheel_venv(tmp_path_factory) -> tuple[Path, Path]:
    """(the wheel, a fresh venv it is installed in)."""
    d = tmp_path_factory.mktemp("package")
    src = d / "src"
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__", "secrets"))
        else:
            src.mkdir(exist_ok=True)
            shutil.copy2(ROOT / name, src / name)
    r = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--wheel-dir", d / "dist", src], d)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    (wheel,) = (d / "dist").glob("agm_robotics-*.whl")
    r = _run([sys.executable, "-m", "venv", d / "venv"], d)
    assert r.returncode == 0, r.stderr
    r = _run([d / "venv" / "bin" / "python", "-m", "pip", "install", "--quiet", wheel], d)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return wheel, d / "venv"


def test_the_wheel_plans_the_papers_mission_from_its_own_grammars(wheel_venv, tmp_path):
    _, venv = wheel_venv
    r = _run([venv / "bin" / "python", "-m", "agm.resources"], tmp_path)
    assert r.returncode == 0, r.stderr
    share = Path(r.stdout.strip())
    assert share.parts[-2:] == ("agm", "share") and "site-packages" in share.parts, share
    g = share / "grammars"
    r = _run([venv / "bin" / "agm", "plan", g / "mug.aggl", g / "mug-world.xml", g / "mug-mission.aggt"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("# plan: 14 steps, cost 15"), r.stdout
    assert r.stdout.strip().splitlines()[-1].startswith("modelMugInTable@")
    assert (share / "configs" / "mug-sim.toml").is_file() and (share / "configs" / "secure" / "acl.json5").is_file()


def test_the_wheel_holds_only_agm_packages_and_its_licence(wheel_venv):
    wheel, venv = wheel_venv
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"agm", "agm_services", "agm_sim"}, tops
    assert not any("/secrets/" in n for n in names)
    info = next(n.split("/")[0] for n in names if n.endswith(".dist-info/METADATA"))
    meta = zipfile.ZipFile(wheel).read(f"{info}/METADATA").decode()
    assert "Name: agm-robotics" in meta and "License-Expression: GPL-3.0-or-later" in meta
    assert f"{info}/licenses/LICENSE" in names
    site = next((venv / "lib").glob("python3*/site-packages"))
    assert not {"services", "sim", "perception"} & {p.name for p in site.iterdir()}


def test_a_command_says_which_extra_it_needs(wheel_venv, tmp_path):
    _, venv = wheel_venv
    r = _run([venv / "bin" / "agm", "status", "--robot", "mug"], tmp_path)
    assert r.returncode == 2 and "pip install 'agm-robotics[runtime]'" in r.stderr, r.stderr
    r = _run([venv / "bin" / "agm", "demo"], tmp_path)
    assert r.returncode == 2 and "pip install 'agm-robotics[sim]'" in r.stderr, r.stderr
