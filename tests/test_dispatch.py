"""The node's dispatch tables: every message type and every timer kind has its handler."""

from __future__ import annotations

import ast
import inspect
import re
import typing
from pathlib import Path

from collabtask import protocol
from collabtask.protocol import Message
from collabtask.protocol._node import MESSAGE_HANDLERS, TIMER_HANDLERS

PROTOCOL = Path(protocol.__file__).resolve().parent


def _sources() -> dict[str, str]:
    return {p.stem: p.read_text() for p in sorted(PROTOCOL.glob("*.py"))}


def test_every_wire_message_type_has_a_handler_of_its_role() -> None:
    kinds = set(typing.get_args(Message))
    assert kinds and set(MESSAGE_HANDLERS) == kinds
    for kind, (role, handler) in MESSAGE_HANDLERS.items():
        assert handler is vars(role)[handler.__name__], (kind, role)
        params = list(inspect.signature(handler).parameters)
        assert params[:1] == ["self"] and len(params) == 4, kind


def test_every_timer_kind_armed_anywhere_has_a_handler_and_none_is_dead() -> None:
    armed: set[str] = set()
    for text in _sources().values():
        # a timer is armed with a literal key, directly or through a local ``key``
        armed |= set(re.findall(r"(?:set_timer\(\s*|key = )\(\s*\"(\w+)\"", text))
    assert armed == set(TIMER_HANDLERS)
    for kind, (role, handler) in TIMER_HANDLERS.items():
        assert handler is vars(role)[handler.__name__], kind
        assert handler.__name__ == f"on_timer_{kind}"


def test_no_handler_is_found_by_a_name_built_at_run_time() -> None:
    for name, text in _sources().items():
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "getattr":
                raise AssertionError(f"{name}.py calls getattr")


def test_the_protocol_modules_import_each_other_without_a_cycle() -> None:
    graph: dict[str, set[str]] = {}
    for name, text in _sources().items():
        deps: set[str] = set()
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                if node.module:
                    deps.add(node.module)
                else:
                    deps |= {a.name for a in node.names}
        graph[name] = deps
    done: set[str] = set()

    def visit(mod: str, path: tuple[str, ...]) -> None:
        assert mod not in path, " -> ".join((*path, mod))
        if mod in done:
            return
        for dep in graph.get(mod, ()):
            visit(dep, (*path, mod))
        done.add(mod)

    for mod in graph:
        visit(mod, ())
