"""The ASGI application: the page, a JSON API for the operator's commands, a websocket feed.

Routes
------
``GET /``                 the page (``static/index.html``)
``GET /static/...``       its script and style sheet (shipped in the package; no CDN)
``GET /api/state``        one full world snapshot (what the websocket pushes)
``GET /api/templates``    what can be injected: templates with their roles, then task kinds
``GET /api/costs?task=G/I`` every bidder's cost function for one executable task
``POST /api/inject``      ``{"template", "x", "y", "params"?}`` -> ``{"group"}``
``POST /api/retract``     ``{"group"}``
``POST /api/modify``      ``{"group", "template"?, "x"?, "y"?, "params"?}``
``POST /api/control``     ``{"paused"?, "speed"?, "step"?}`` (simulation only)
``WS /ws``                pushes ``{"type": "world", ...}`` frames every ``push_interval``

Bad requests get a 4xx JSON ``{"error": "..."}`` naming the field; nothing
the page sends can raise out of a handler.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import AsyncIterator, Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from collabtask.protocol import LocalProtocolError, TaskRequest, WireGeo

from ._binding import Binding, ConsoleError
from ._world import MESSAGE_TYPES, TASK_STATES, World

__all__ = ["Console", "create_app", "static_dir"]


def static_dir() -> Path:
    """Directory of the page's assets inside the installed package."""
    return Path(str(resources.files("collabtask.console").joinpath("static")))


class BadRequest(ValueError):
    """A request the page should not have sent; the message names the field."""


class Console:
    """The binding and the world drawn from it; :meth:`refresh` moves news from one to the other."""

    def __init__(self, binding: Binding) -> None:
        self.binding = binding
        self.world = World(binding.node_id)

    def refresh(self) -> None:
        traffic, events = self.binding.drain()
        self.world.ingest(traffic, events, self.binding.groups(), self.binding.now)

    def clock(self) -> dict[str, Any]:
        b = self.binding
        return {
            "paused": b.paused,
            "speed": b.speed,
            "controllable": b.controllable,
            "title": b.title,
            "node": b.node_id,
        }

    def snapshot(self, since_timeline: int = 0, since_alert: int = 0) -> dict[str, Any]:
        self.refresh()
        return self.world.snapshot(
            now=self.binding.now,
            vehicles=self.binding.vehicles(),
            since_timeline=since_timeline,
            since_alert=since_alert,
            clock=self.clock(),
        )

    def templates(self) -> list[dict[str, Any]]:
        lib = self.binding.library
        out: list[dict[str, Any]] = []
        for name, t in sorted(lib.templates.items()):
            out.append(
                {
                    "name": name,
                    "description": t.description,
                    "roles": [{"name": r.name, "kind": r.kind} for r in t.roles],
                    "composite": True,
                }
            )
        for name, k in sorted(lib.kinds.items()):
            out.append(
                {
                    "name": name,
                    "description": getattr(k, "description", ""),
                    "roles": [{"name": name, "kind": name}],
                    "composite": False,
                }
            )
        return out

    # ---- commands

    def _request(self, body: Mapping[str, Any], base: TaskRequest | None = None) -> TaskRequest:
        template = body.get("template", base.template if base else None)
        if not isinstance(template, str) or not template:
            raise BadRequest("template: expected a template or task kind name")
        if template not in self.binding.library:
            known = ", ".join(self.binding.library.names)
            raise BadRequest(f"template: unknown {template!r} (known: {known})")
        x = body.get("x", base.location[0] if base else None)
        y = body.get("y", base.location[1] if base else None)
        for name, v in (("x", x), ("y", y)):
            if not _number(v):
                raise BadRequest(f"{name}: expected a finite number, got {v!r}")
        params = body.get("params", dict(base.params) if base else {})
        if not isinstance(params, dict):
            raise BadRequest("params: expected an object of numbers")
        for k, v in params.items():
            if not _number(v):
                raise BadRequest(f"params.{k}: expected a finite number, got {v!r}")
        return TaskRequest(template, (float(x), float(y)), {k: float(v) for k, v in params.items()})

    def inject(self, body: Mapping[str, Any]) -> str:
        request = self._request(body)
        try:
            group = self.binding.inject(request)
        except LocalProtocolError as exc:
            raise BadRequest(str(exc)) from None
        self.world.note_injected(group, self.binding.now)
        self.refresh()
        return group

    def _group(self, body: Mapping[str, Any]) -> str:
        group = body.get("group")
        if not isinstance(group, str) or not group:
            raise BadRequest("group: expected a task id")
        group = group.split("/")[0]
        if group not in {r.group for r in self.binding.groups()}:
            raise LookupError(f"group: unknown task {group!r}")
        return group

    def retract(self, body: Mapping[str, Any]) -> str:
        group = self._group(body)
        try:
            self.binding.retract(group)
        except LocalProtocolError as exc:
            raise BadRequest(str(exc)) from None
        self.world.note_retracted(group, self.binding.now)
        self.refresh()
        return group

    def modify(self, body: Mapping[str, Any]) -> str:
        group = self._group(body)
        rec = next(r for r in self.binding.groups() if r.group == group)
        if isinstance(rec.request.x, WireGeo):
            raise BadRequest(f"{group}: a geographic target; this console edits targets in metres")
        base = TaskRequest(rec.request.template, (rec.request.x, rec.request.y), rec.request.params)
        request = self._request(body, base)
        try:
            self.binding.modify(group, request)
        except LocalProtocolError as exc:
            raise BadRequest(str(exc)) from None
        self.refresh()
        return group

    def control(self, body: Mapping[str, Any]) -> dict[str, Any]:
        paused = body.get("paused")
        speed = body.get("speed")
        step = body.get("step")
        if paused is not None and not isinstance(paused, bool):
            raise BadRequest("paused: expected true or false")
        if speed is not None and not _number(speed):
            raise BadRequest("speed: expected a number")
        if step is not None and not (_number(step) and 0 <= step <= 600):
            raise BadRequest("step: expected mission seconds between 0 and 600")
        if not self.binding.controllable and (paused or speed is not None or step):
            raise BadRequest("a live team runs on the wall clock: it cannot be paused or sped up")
        try:
            self.binding.control(paused=paused, speed=speed)
        except ConsoleError as exc:
            raise BadRequest(str(exc)) from None
        if step:
            advance = getattr(self.binding, "advance", None)
            if advance is not None:
                advance(float(step))
        return self.clock()


def _number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _error(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


async def _json(request: Request) -> dict[str, Any]:
    try:
        body = await request.json()
    except ValueError:
        raise BadRequest("body: expected a JSON object") from None
    if not isinstance(body, dict):
        raise BadRequest("body: expected a JSON object")
    return body


def create_app(binding: Binding, *, push_interval: float = 0.25, drive: bool = True) -> Starlette:
    """The console's ASGI app over ``binding``.

    With ``drive`` the app runs ``binding.run()`` for its lifetime (the
    simulation advancing in real time); tests that step the clock by hand
    pass ``drive=False``.
    """
    console = Console(binding)
    static = static_dir()

    async def page(request: Request) -> Response:
        return FileResponse(static / "index.html", media_type="text/html")

    async def state(request: Request) -> Response:
        return JSONResponse(console.snapshot())

    async def templates(request: Request) -> Response:
        return JSONResponse(
            {
                "templates": console.templates(),
                "message_types": list(MESSAGE_TYPES),
                "task_states": list(TASK_STATES),
            }
        )

    async def costs(request: Request) -> Response:
        task = request.query_params.get("task", "")
        group, _, index = task.rpartition("/")
        if not group or not index.isdigit():
            return _error(400, "task: expected GROUP/INDEX, e.g. console#1a2b.1/0")
        console.refresh()
        found = console.world.costs(group, int(index))
        if found is None:
            return _error(404, f"task: no bids heard for {task!r}")
        return JSONResponse(found)

    def command(fn: Any) -> Any:
        async def handler(request: Request) -> Response:
            try:
                body = await _json(request)
                result = fn(body)
            except BadRequest as exc:
                return _error(400, str(exc))
            except LookupError as exc:
                return _error(404, str(exc.args[0]) if exc.args else "not found")
            except ConsoleError as exc:
                return _error(409, str(exc))
            return JSONResponse(result if isinstance(result, dict) else {"group": result})

        return handler

    async def feed(ws: WebSocket) -> None:
        await ws.accept()
        since_timeline = 0
        since_alert = 0
        try:
            while True:
                frame = console.snapshot(since_timeline, since_alert)
                if frame["timeline"]:
                    since_timeline = frame["timeline"][-1]["seq"]
                if frame["alerts"]:
                    since_alert = frame["alerts"][-1]["seq"]
                await ws.send_json(frame)
                await asyncio.sleep(push_interval)
        except (WebSocketDisconnect, RuntimeError):
            return

    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        task = asyncio.create_task(binding.run()) if drive else None
        try:
            yield
        finally:
            if task is not None:
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task

    app = Starlette(
        routes=[
            Route("/", page),
            Route("/api/state", state),
            Route("/api/templates", templates),
            Route("/api/costs", costs),
            Route("/api/inject", command(console.inject), methods=["POST"]),
            Route("/api/retract", command(console.retract), methods=["POST"]),
            Route("/api/modify", command(console.modify), methods=["POST"]),
            Route("/api/control", command(console.control), methods=["POST"]),
            WebSocketRoute("/ws", feed),
            Mount("/static", StaticFiles(directory=static), name="static"),
        ],
        lifespan=lifespan,
    )
    app.state.console = console
    return app
