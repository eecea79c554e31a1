"""collabtask.protocol is sans-IO: no clocks, sockets, event loops, threads, global randomness
or file writing (it may read key files; the command line writes them)."""

from __future__ import annotations

import ast
from collections.abc import Callable
from pathlib import Path

import collabtask.protocol

PACKAGE = Path(collabtask.protocol.__file__).parent
FORBIDDEN_MODULES = {
    "time",
    "socket",
    "asyncio",
    "threading",
    "selectors",
    "datetime",
    # processes and file writing
    "os",
    "shutil",
    "subprocess",
    "tempfile",
    "sqlite3",
}
# The only things the core may take from ``random`` are the type of an injected generator.
ALLOWED_FROM_RANDOM = {"Random"}
# Calls that write, create or remove files (``open`` is refused whatever its mode).
WRITING_CALLS = {"open", "write_text", "write_bytes", "mkdir", "touch", "unlink", "rename"}

Check = Callable[[Path, ast.AST], list[str]]


def sources(package: Path) -> list[Path]:
    """Every module of ``package``, subpackages included."""
    files = sorted(package.rglob("*.py"))
    assert files, f"no sources found in {package}"
    return files


def forbidden_imports(path: Path, node: ast.AST) -> list[str]:
    names: list[str] = []
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
        names = [node.module]
    return [
        f"{path.name}:{node.lineno} imports {name}"
        for name in names
        if name.split(".")[0] in FORBIDDEN_MODULES
    ]


def global_random(path: Path, node: ast.AST) -> list[str]:
    if isinstance(node, ast.ImportFrom) and node.module == "random":
        bad = {a.name for a in node.names} - ALLOWED_FROM_RANDOM
        if bad:
            return [f"{path.name}:{node.lineno} from random import {sorted(bad)}"]
    if (
        isinstance(node, ast.Attribute)
        and isinstance(node.value, ast.Name)
        and node.value.id == "random"
        and node.attr not in ALLOWED_FROM_RANDOM
    ):
        return [f"{path.name}:{node.lineno} random.{node.attr}"]
    return []


def file_writing(path: Path, node: ast.AST) -> list[str]:
    if not isinstance(node, ast.Call):
        return []
    f = node.func
    name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
    return [f"{path.name}:{node.lineno} calls {name}"] if name in WRITING_CALLS else []


def offenders(package: Path, check: Check) -> list[str]:
    """What ``check`` finds in every module of ``package``."""
    found = []
    for path in sources(package):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            found += check(path, node)
    return found


def test_protocol_imports_no_clock_socket_event_loop_thread_or_file_system() -> None:
    assert offenders(PACKAGE, forbidden_imports) == []


def test_protocol_never_uses_the_global_random_generator() -> None:
    assert offenders(PACKAGE, global_random) == []


def test_protocol_writes_no_files() -> None:
    assert offenders(PACKAGE, file_writing) == []


def test_the_checks_catch_an_offender_in_a_subpackage(tmp_path: Path) -> None:
    # The checks above, run on a package that breaks every rule once: each must see it.
    package = tmp_path / "protocol"
    (package / "_roles").mkdir(parents=True)
    (package / "__init__.py").write_text("from random import Random\nimport math\n")
    (package / "_roles" / "__init__.py").write_text("")
    (package / "_roles" / "_lead.py").write_text(
        "import time\nimport random\nfrom asyncio import sleep\nimport os.path\n"
        "def f(p):\n    x = random.random()\n    p.write_text('x')\n    open(p, 'w')\n"
    )
    assert offenders(package, forbidden_imports) == [
        "_lead.py:1 imports time",
        "_lead.py:3 imports asyncio",
        "_lead.py:4 imports os.path",
    ]
    assert offenders(package, global_random) == ["_lead.py:6 random.random"]
    assert offenders(package, file_writing) == [
        "_lead.py:7 calls write_text",
        "_lead.py:8 calls open",
    ]
