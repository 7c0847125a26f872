"""The three wings import one way (docs/architecture.md): the engine (agm/) knows nothing of
transport, simulation or perception; the runtime (agm/runtime/) nothing of the components;
components do not import one another (what crosses them is in agm/runtime/messages); sim/
is only the SAPIEN world.  Read from the source (ast), so a violation fails here before it
ships.  The directories services/ and sim/ are the packages agm_services and agm_sim
(pyproject.toml's package-dir)."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("zenoh", "sapien", "open3d")
PACKAGE_OF = {"services": "agm_services", "sim": "agm_sim"}     # directory -> installed package name


def imports(path: Path) -> list[tuple[str, bool]]:
    """(absolute module name, at module level?) of every import in ``path``."""
    rel = path.relative_to(ROOT).with_suffix("")
    package = list(rel.parts[:-1])
    package[:1] = [PACKAGE_OF.get(package[0], package[0])] if package else []
    tree = ast.parse(path.read_text(encoding="utf-8"))
    top = {id(n) for n in tree.body}
    for n in tree.body:     # imports under a module-level `if`/`try` count as module level
        if isinstance(n, (ast.If, ast.Try)):
            top |= {id(c) for c in ast.walk(n)}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, id(node) in top) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            out.append((name, id(node) in top))
    return out


def under(prefix: str, name: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def files(folder: str) -> list[Path]:
    return sorted((ROOT / folder).rglob("*.py"))


def violations(folder: str, forbidden, allow_lazy=()) -> list[str]:
    bad = []
    for f in files(folder):
        rel = str(f.relative_to(ROOT))
        for name, module_level in imports(f):
            if any(under(p, name) for p in forbidden):
                if not module_level and rel in allow_lazy:
                    continue
                bad.append(f"{rel}: imports {name}")
    return bad


def engine_files_only(bad: list[str]) -> list[str]:
    return [b for b in bad if not b.startswith("agm/runtime/")]


def test_the_engine_imports_no_transport_simulation_perception_runtime_or_component():
    bad = engine_files_only(violations("agm", HEAVY + ("agm.runtime", "agm_services", "agm_sim"),
                                       allow_lazy=("agm/cli.py",)))
    assert bad == [], "the engine must stand alone (agm/cli.py may reach the wings lazily):\n" + "\n".join(bad)


def test_the_runtime_imports_no_component_simulation_or_perception():
    bad = violations("agm/runtime", ("agm_services", "agm_sim", "sapien", "open3d"))
    assert bad == [], "\n".join(bad)


@pytest.mark.parametrize("component", sorted(p.name for p in (ROOT / "services").iterdir()
                                             if p.is_dir() and (p / "__init__.py").exists()))
def test_a_component_imports_no_other_component(component):
    others = [f"agm_services.{p.name}" for p in (ROOT / "services").iterdir()
              if p.is_dir() and p.name != component and p.name != "demo"]
    bad = violations(f"services/{component}", others)
    assert bad == [], "components talk over the wire; shared messages live in agm/runtime/messages:\n" + \
        "\n".join(bad)


def test_perception_knows_nothing_of_grammars_nor_of_the_sim():
    engine = ("agm.aggl", "agm.grammar", "agm.planner", "agm.rewrite", "agm.verify", "agm.matching")
    bad = violations("services/perception", engine + ("agm_sim",))
    assert bad == [], "\n".join(bad)


def test_sim_is_only_the_world():
    bad = violations("sim", ("agm", "agm_services", "zenoh"))
    assert bad == [], "\n".join(bad)


def test_the_checker_sees_a_violation(tmp_path, monkeypatch):
    """The checker itself must be able to fail."""
    fake = ROOT / "agm" / "_layers_probe.py"
    fake.write_text("import zenoh\nfrom .runtime import node\n")
    try:
        bad = engine_files_only(violations("agm", HEAVY + ("agm.runtime",)))
        assert "agm/_layers_probe.py: imports zenoh" in bad and "agm/_layers_probe.py: imports agm.runtime" in bad
    finally:
        fake.unlink()


def test_the_engine_and_the_agm_command_load_without_heavy_libraries():
    code = ("import sys, agm, agm.cli, agm.planner, agm.verify, agm.pddl, agm.fastdownward, agm.lint, agm.render\n"
            f"loaded = [m for m in {HEAVY!r} if m in sys.modules]\n"
            "assert not loaded, loaded\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_every_package_is_in_the_install():
    """A non-editable install (the wheel, the Docker image) ships only the listed packages, under
    their installed names: services/x is agm_services.x, sim/ is agm_sim, and no generic
    top-level name (services, sim, perception) reaches site-packages."""
    import tomllib
    st = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed, dirs = set(st["packages"]), st["package-dir"]
    assert dirs["agm_services"] == "services" and dirs["agm_sim"] == "sim"
    found = {".".join([PACKAGE_OF.get(p.parts[0], p.parts[0]), *p.parts[1:]])
             for top in ("agm", "services", "sim")
             for p in (i.parent.relative_to(ROOT) for i in (ROOT / top).rglob("__init__.py"))}
    assert found - listed == set(), "add to [tool.setuptools] packages: " + ", ".join(sorted(found - listed))
    assert {name.split(".")[0] for name in listed} == {"agm", "agm_services", "agm_sim"}
