"""The import graph of ``collabtask``: no cycles, no private crossings (issue 15).

Every module of ``src/collabtask`` is parsed with :mod:`ast`; every import
counts wherever it stands -- at module level, inside a function (a late
import), under ``if TYPE_CHECKING:`` -- and so does
``importlib.import_module("literal")``.  A late import that dodges a cycle
at run time is still the cycle in the design (docs/STYLE: "the cycle is the
design telling you a piece lives in the wrong place").

Edges.  ``import a.b.c`` and ``from a.b.c import n`` run ``a.b.c``, so they
are edges to ``a.b.c`` (and to ``a.b.c.n`` when ``n`` is a submodule).
Packages are modules like any other: ``pkg`` means ``pkg/__init__.py``.  The
one edge Python adds implicitly -- importing ``pkg._m`` first runs ``pkg`` --
is not drawn for the importer's own ancestors, which are always loaded
before it: so ``from . import _sibling`` in ``pkg/_m.py`` is an edge to
``pkg._sibling`` only.  But a submodule that takes *names* from its own
package (``from . import thing`` or ``from pkg import thing``, where
``thing`` is not a submodule) reads ``pkg/__init__.py``, and when that
``__init__`` imports the submodule back, the pair is a cycle and is reported.

Private crossings.  An underscore module ``a.b._c`` (or anything below it)
is private to the package that holds it, ``a.b``, and to that package's
subpackages; importing it from anywhere else is a crossing.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import collabtask

SOURCE = Path(collabtask.__file__).parent


# --------------------------------------------------------------------------- the checker


@dataclass(frozen=True, order=True)
class Import:
    """One edge of the graph: ``importer`` runs ``imported`` (line ``line``)."""

    importer: str
    imported: str
    line: int


def module_names(root: Path) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` under the package at ``root``."""
    names: dict[str, Path] = {}
    for path in sorted(root.rglob("*.py")):
        parts = [root.name, *path.relative_to(root).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts.pop()
        names[".".join(parts)] = path
    return names


def _is_package(name: str, files: Mapping[str, Path]) -> bool:
    return name in files and files[name].name == "__init__.py"


def _resolve(importer: str, level: int, module: str | None, files: Mapping[str, Path]) -> str:
    """The absolute name of a (possibly relative) ``from`` import's module."""
    if level == 0:
        return module or ""
    base = importer.split(".")
    if not _is_package(importer, files):
        base.pop()  # a module's relative imports start from its package
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join([*base, module] if module else base)


def _ancestors(name: str) -> set[str]:
    parts = name.split(".")
    return {".".join(parts[:i]) for i in range(1, len(parts))}


def _targets(importer: str, node: ast.AST, files: Mapping[str, Path]) -> Iterator[str]:
    """The modules of the tree that one import statement or call runs."""
    if isinstance(node, ast.Import):
        for alias in node.names:
            yield alias.name
    elif isinstance(node, ast.ImportFrom):
        module = _resolve(importer, node.level, node.module, files)
        names_read = False
        for alias in node.names:
            sub = f"{module}.{alias.name}"
            if sub in files:
                yield sub
            else:
                names_read = True
        # The package itself is run (and its names read) unless it is one of
        # the importer's own ancestors and only submodules are taken from it.
        if names_read or module not in _ancestors(importer):
            yield module
    elif (
        isinstance(node, ast.Call)
        and node.args
        and isinstance(node.args[0], ast.Constant)
        and isinstance(node.args[0].value, str)
        and (
            (isinstance(node.func, ast.Attribute) and node.func.attr == "import_module")
            or (isinstance(node.func, ast.Name) and node.func.id == "import_module")
        )
    ):
        yield node.args[0].value


def named_private_modules(root: Path) -> list[Import]:
    """Underscore modules of the tree named by a string anywhere (a table of modules
    loaded lazily by name, say): a crossing as much as an import statement."""
    files = module_names(root)
    edges: set[Import] = set()
    for importer, path in files.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Constant)
                and isinstance(node.value, str)
                and node.value in files
                and node.value != importer
                and _owner(node.value) is not None
            ):
                edges.add(Import(importer, node.value, node.lineno))
    return sorted(edges)


def imports(root: Path) -> list[Import]:
    """Every edge between modules of the package at ``root``."""
    files = module_names(root)
    edges: set[Import] = set()
    for importer, path in files.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            for target in _targets(importer, node, files):
                # ``import a.b.c`` names a module; keep the longest part that is ours.
                while target and target not in files:
                    target = target.rpartition(".")[0]
                if target and target != importer:
                    edges.add(Import(importer, target, getattr(node, "lineno", 0)))
    return sorted(edges)


def cycles(edges: Iterable[Import]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), sorted."""
    graph: dict[str, set[str]] = {}
    for e in edges:
        graph.setdefault(e.importer, set()).add(e.imported)
        graph.setdefault(e.imported, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def _owner(module: str) -> str | None:
    """The package an underscore module is private to (None: the module is public)."""
    parts = module.split(".")
    for i, part in enumerate(parts):
        if part.startswith("_") and not part.startswith("__"):
            return ".".join(parts[:i])
    return None


def crossings(edges: Iterable[Import]) -> list[Import]:
    """Imports of another package's underscore module."""
    out = []
    for e in edges:
        owner = _owner(e.imported)
        if owner is not None and e.importer != owner and not e.importer.startswith(owner + "."):
            out.append(e)
    return out


def _describe_cycle(component: list[str], edges: Iterable[Import]) -> str:
    inside = set(component)
    links = [
        f"{e.importer} -> {e.imported} (line {e.line})"
        for e in edges
        if e.importer in inside and e.imported in inside
    ]
    return f"{', '.join(component)}:\n    " + "\n    ".join(links)


# --------------------------------------------------------------------------- collabtask


def test_collabtask_has_no_import_cycle() -> None:
    edges = imports(SOURCE)
    found = cycles(edges)
    assert not found, "import cycles:\n  " + "\n  ".join(_describe_cycle(c, edges) for c in found)


def test_no_module_imports_another_packages_private_module() -> None:
    found = crossings(imports(SOURCE) + named_private_modules(SOURCE))
    assert not found, "private crossings:\n  " + "\n  ".join(
        f"{e.importer} imports {e.imported} (line {e.line})" for e in found
    )


def test_the_checker_sees_the_whole_tree() -> None:
    # A checker that parsed nothing would pass: it must see the known edges.
    edges = {(e.importer, e.imported) for e in imports(SOURCE)}
    assert ("collabtask.console._live", "collabtask.net") in edges
    assert ("collabtask.protocol", "collabtask.protocol._wire") in edges
    assert len(module_names(SOURCE)) > 50


# --------------------------------------------------------------------------- the checker's own tests


def _tree(root: Path, files: Mapping[str, str]) -> Path:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return root / "pkg"


def test_a_clean_tree_passes(tmp_path: Path) -> None:
    root = _tree(
        tmp_path,
        {
            "pkg/__init__.py": "from .core import thing\nfrom . import _helper\n",
            "pkg/_helper.py": "",
            "pkg/core/__init__.py": "from ._impl import thing\n",
            "pkg/core/_impl.py": "from . import _util\nfrom .._helper import x\nthing = 1\n",
            "pkg/core/_util.py": "",
            "pkg/cli.py": "import importlib\nimportlib.import_module('pkg.core')\n",
        },
    )
    edges = imports(root)
    assert ("pkg.core._impl", "pkg.core._util") in {(e.importer, e.imported) for e in edges}
    assert ("pkg.cli", "pkg.core") in {(e.importer, e.imported) for e in edges}
    assert cycles(edges) == []
    assert crossings(edges) == []


def test_a_late_import_cycle_is_found_and_named(tmp_path: Path) -> None:
    root = _tree(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/a.py": "from pkg import b\n",
            "pkg/b.py": "def f():\n    from . import c\n",
            "pkg/c.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import pkg.a\n",
            "pkg/d.py": "import pkg.a\n",
        },
    )
    assert cycles(imports(root)) == [["pkg.a", "pkg.b", "pkg.c"]]


def test_a_cycle_through_import_module_is_found(tmp_path: Path) -> None:
    root = _tree(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/x/__init__.py": "from ._m import y\n",
            "pkg/x/_m.py": "import importlib\ny = importlib.import_module('pkg.z')\n",
            "pkg/z.py": "from pkg.x import y\n",
        },
    )
    assert cycles(imports(root)) == [["pkg.x", "pkg.x._m", "pkg.z"]]


def test_a_submodule_reading_names_from_its_own_package_is_a_cycle(tmp_path: Path) -> None:
    root = _tree(
        tmp_path,
        {
            "pkg/__init__.py": "from ._a import A\nfrom ._b import B\n",
            "pkg/_a.py": "A = 1\n",
            "pkg/_b.py": "from . import A\nB = A\n",
        },
    )
    assert cycles(imports(root)) == [["pkg", "pkg._b"]]


def test_a_private_crossing_is_found_and_named(tmp_path: Path) -> None:
    root = _tree(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/_root_helper.py": "",
            "pkg/a/__init__.py": "",
            "pkg/a/_wire.py": "",
            "pkg/a/sub/__init__.py": "from .._wire import x\n",  # a subpackage: allowed
            "pkg/b/__init__.py": "",
            "pkg/b/_user.py": "def f():\n    from pkg.a._wire import x\n",
            "pkg/b/user.py": "from ..a import _wire\n",
            "pkg/c.py": "from . import _root_helper\n",  # the root's own module: allowed
        },
    )
    found = {(e.importer, e.imported) for e in crossings(imports(root))}
    assert found == {("pkg.b._user", "pkg.a._wire"), ("pkg.b.user", "pkg.a._wire")}


def test_a_private_module_named_by_a_string_elsewhere_is_a_crossing(tmp_path: Path) -> None:
    root = _tree(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/a/__init__.py": "LOADER = 'pkg.a._own'\n",  # its own package: allowed
            "pkg/a/_own.py": "",
            "pkg/a/cmd.py": "",
            "pkg/cli.py": "COMMANDS = {'x': 'pkg.a._own', 'y': 'pkg.a.cmd', 'z': 'pkg.a._gone'}\n",
        },
    )
    found = {(e.importer, e.imported) for e in crossings(named_private_modules(root))}
    assert found == {("pkg.cli", "pkg.a._own")}


def test_no_module_of_the_package_is_over_800_lines() -> None:
    """Issue 15's ceiling: a module longer than this is two modules."""
    root = Path(collabtask.__file__).parent
    long = {
        str(p.relative_to(root)): n
        for p in root.rglob("*.py")
        if (n := len(p.read_text(encoding="utf-8").splitlines())) > 800
    }
    assert long == {}, long
