"""Architecture rules of the engine, checked on its source.

A module keeps its private names (``_name``) to itself: ``x._name`` may appear
only where ``x`` is ``self``/``cls`` or ``_name`` is defined in the same module
(a function, method or class of that name, a ``self._name = ...`` /
``cls._name = ...`` assignment, a ``__slots__`` entry, or a module- or
class-level assignment).  State's caches, for instance, are filled by State's
own methods, never by the rewriting code that creates states.
"""

from __future__ import annotations

import ast
from pathlib import Path

AGM = Path(__file__).resolve().parent.parent / "agm"

# The public API of ``collections.namedtuple`` is spelled with an underscore.
NAMEDTUPLE_API = frozenset({"_replace", "_asdict", "_fields", "_make", "_field_defaults"})


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _is_self(node: ast.AST) -> bool:
    return isinstance(node, ast.Name) and node.id in ("self", "cls")


def defined_private_names(tree: ast.AST) -> set[str]:
    """The private names a module defines itself."""
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out.add(node.name)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store) and _is_self(node.value):
            out.add(node.attr)
        elif isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                for n in ast.walk(t):
                    if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store):
                        out.add(n.id)
                if isinstance(t, ast.Name) and t.id == "__slots__" and node.value is not None:
                    for c in ast.walk(node.value):
                        if isinstance(c, ast.Constant) and isinstance(c.value, str):
                            out.add(c.value)
    return {n for n in out if _private(n)}


def foreign_private_accesses(source: str, filename: str = "<module>") -> list[str]:
    """Every ``x._name`` in ``source`` (x not self/cls) whose ``_name`` the
    module does not define: "file:line: expr"."""
    tree = ast.parse(source, filename)
    own = defined_private_names(tree)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _private(node.attr) and not _is_self(node.value) \
                and node.attr not in own and node.attr not in NAMEDTUPLE_API:
            out.append(f"{filename}:{node.lineno}: {ast.unparse(node)}")
    return sorted(out)


def test_the_checker_catches_a_foreign_private_access():
    src = ("class A:\n"
           "    def __init__(self):\n"
           "        self._mine = 1\n"
           "    def f(self, other):\n"
           "        return other._mine, self._mine, self.__dict__\n"
           "def g(st):\n"
           "    st._cache = None\n"
           "    return st._theirs\n")
    found = foreign_private_accesses(src, "m.py")
    assert found == ["m.py:7: st._cache", "m.py:8: st._theirs"]


def test_no_module_touches_another_modules_private_names():
    problems = []
    files = sorted(AGM.rglob("*.py"))
    assert files
    for path in files:
        problems += foreign_private_accesses(path.read_text(), str(path.relative_to(AGM.parent)))
    assert not problems, "private names used outside their module:\n" + "\n".join(problems)
