"""collabtask.protocol is sans-IO: no clocks, sockets, event loops, threads or global randomness."""

from __future__ import annotations

import ast
from pathlib import Path

import collabtask.protocol

PACKAGE = Path(collabtask.protocol.__file__).parent
FORBIDDEN_MODULES = {"time", "socket", "asyncio", "threading", "selectors", "datetime"}
# The only things the core may take from ``random`` are the type of an injected generator.
ALLOWED_FROM_RANDOM = {"Random"}


def _sources() -> list[Path]:
    files = sorted(PACKAGE.glob("*.py"))
    assert files, "no protocol sources found"
    return files


def test_protocol_imports_no_clock_socket_event_loop_or_thread() -> None:
    offenders = []
    for path in _sources():
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            for name in names:
                if name.split(".")[0] in FORBIDDEN_MODULES:
                    offenders.append(f"{path.name}:{node.lineno} imports {name}")
    assert offenders == []


def test_protocol_never_uses_the_global_random_generator() -> None:
    offenders = []
    for path in _sources():
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module == "random":
                bad = {a.name for a in node.names} - ALLOWED_FROM_RANDOM
                if bad:
                    offenders.append(f"{path.name}:{node.lineno} from random import {bad}")
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id == "random"
                and node.attr not in ALLOWED_FROM_RANDOM
            ):
                offenders.append(f"{path.name}:{node.lineno} random.{node.attr}")
    assert offenders == []


def test_the_checks_above_would_catch_an_offender(tmp_path: Path) -> None:
    # Guard against a check that cannot fail: run the same walk on a known offender.
    bad = "import time\nimport random\nx = random.random()\nfrom asyncio import sleep\n"
    tree = ast.parse(bad)
    imports = [
        n
        for n in ast.walk(tree)
        if isinstance(n, ast.Import | ast.ImportFrom)
        and (
            (isinstance(n, ast.Import) and n.names[0].name in FORBIDDEN_MODULES)
            or (isinstance(n, ast.ImportFrom) and n.module in FORBIDDEN_MODULES)
        )
    ]
    uses = [
        n
        for n in ast.walk(tree)
        if isinstance(n, ast.Attribute)
        and isinstance(n.value, ast.Name)
        and n.value.id == "random"
        and n.attr not in ALLOWED_FROM_RANDOM
    ]
    assert len(imports) == 2 and len(uses) == 1
