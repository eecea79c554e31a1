"""The ASGI application: the page, a JSON API for the operator's commands, a websocket feed.

Routes
------
``GET /``                 the page (``static/index.html``)
``GET /static/...``       its scripts, style sheet and Leaflet (shipped in the package; no CDN)
``GET /api/config``       the map: origin, operating area, tile source, overlays; task parameters
``GET /api/state``        one full world snapshot (what the websocket pushes)
``GET /api/templates``    what can be injected: templates with their roles, then task kinds
``GET /api/costs?task=G/I`` every bidder's cost function for one executable task
``POST /api/inject``      ``{"template", "lat", "lon" | "x", "y", "params"?, "request_id"?}``
``POST /api/retract``     ``{"group", "request_id"?}``
``POST /api/modify``      ``{"group", "template"?, "lat"?, "lon"? | "x"?, "y"?, "params"?, ...}``
``POST /api/ack``         ``{"alerts": [id, ...]}`` or ``{}`` (every alert)
``POST /api/control``     ``{"paused"?, "speed"?, "step"?}`` (simulation only)
``POST /api/import``      ``{"filename", "text", "template"?}``: missions from a GeoJSON/FIRMS file
``GET /api/export?format=plan|geojson`` the awarded plan (QGroundControl ``.plan``, GeoJSON)
``WS /ws``                pushes ``{"type": "world", ...}`` frames every ``push_interval``

Bad requests get a 4xx JSON ``{"error": "..."}`` naming the field; nothing
the page sends can raise out of a handler.  A command carrying a
``request_id`` it already succeeded with gets the first answer again and is
not repeated (a double-clicked Inject makes one mission).  Targets outside
the operating area (:class:`~._map.MapFrame`) are a 400 saying so.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections import OrderedDict
from collections.abc import AsyncIterator, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from collabtask.geo import GeoPoint
from collabtask.protocol import LocalProtocolError, TaskRequest
from collabtask.tasks import PARAMS

from ._binding import BadRequest, Binding, ConsoleError
from ._map import DEFAULT_ORIGIN, MapFrame
from ._missions import MissingPackage, MissionFiles
from ._world import MESSAGE_TYPES, TASK_STATES, World

__all__ = ["Console", "MapOptions", "create_app", "static_dir"]

_REQUEST_IDS = 1024
"""Command answers remembered by request id (idempotent retries and double clicks)."""


@dataclass(frozen=True, slots=True)
class MapOptions:
    """How the page draws the map (``collabtask console --origin/--area/--tiles/--overlay``)."""

    origin: GeoPoint | None = None
    """WGS84 of local (0, 0) when the team declares none (default :data:`DEFAULT_ORIGIN`)."""
    area: Sequence[tuple[float, float]] = ()
    """Operating area polygon in local metres, narrowing the team's rectangle."""
    tiles: str = ""
    """A tile URL template (``https://tile.example/{z}/{x}/{y}.png``); empty: the offline grid."""
    attribution: str = ""
    """Credit for the tile source, shown on the map."""
    overlays: Sequence[tuple[str, Any]] = ()
    """GeoJSON overlays drawn on the map: ``(name, GeoJSON object)``."""


def static_dir() -> Path:
    """Directory of the page's assets inside the installed package."""
    return Path(str(resources.files("collabtask.console").joinpath("static")))


class Console:
    """The binding and the world drawn from it; :meth:`refresh` moves news from one to the other."""

    def __init__(self, binding: Binding, options: MapOptions | None = None) -> None:
        self.binding = binding
        self.world = World(binding.node_id)
        self.options = options or MapOptions()
        declared = getattr(binding, "origin", None) or self.options.origin
        self.map = MapFrame(
            origin=declared or DEFAULT_ORIGIN,
            team_area=getattr(binding, "area", None),
            area=tuple(self.options.area),
            origin_declared=declared is not None,
        )
        self.missions = MissionFiles(self)
        self._answers: OrderedDict[tuple[str, str], Any] = OrderedDict()
        # A team that declares an origin sends its targets as WGS84 (docs/geography.md):
        # the page's plane is the team's, and what the console injects travels the same way.
        self.geographic = getattr(binding, "origin", None) is not None
        self.world.plane = self.map.plane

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
            "epoch": getattr(b, "epoch", None),
        }

    def config(self) -> dict[str, Any]:
        """What the page needs before its first frame: the map and the inject form."""
        o = self.options
        return {
            **self.map.config(),
            "tiles": {"url": o.tiles, "attribution": o.attribution} if o.tiles else None,
            "overlays": [{"name": n, "geojson": g} for n, g in o.overlays],
            "params": [{"name": k, "description": v} for k, v in PARAMS.items()],
            "missions": self.missions.available(),
        }

    def snapshot(self, since_timeline: int = 0) -> dict[str, Any]:
        self.refresh()
        frame = self.world.snapshot(
            now=self.binding.now,
            vehicles=self.binding.vehicles(),
            since_timeline=since_timeline,
            clock=self.clock(),
        )
        return self.map.annotate(frame)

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

    def request(self, body: Mapping[str, Any]) -> TaskRequest:
        """The request an inject body describes, checked as :meth:`inject` checks it; nothing
        is sent (``collabtask ros2`` prices an RMF bid notice with it)."""
        return self._request(body)

    def _request(self, body: Mapping[str, Any], base: TaskRequest | None = None) -> TaskRequest:
        template = body.get("template", base.template if base else None)
        if not isinstance(template, str) or not template:
            raise BadRequest("template: expected a template or task kind name")
        if template not in self.binding.library:
            known = ", ".join(self.binding.library.names)
            raise BadRequest(f"template: unknown {template!r} (known: {known})")
        x, y = self._where(body, base)
        params = body.get("params", dict(base.params) if base else {})
        if not isinstance(params, dict):
            raise BadRequest("params: expected an object of numbers")
        for k, v in params.items():
            if k not in PARAMS:
                raise BadRequest(f"params.{k}: unknown parameter (known: {', '.join(PARAMS)})")
            if not _number(v):
                raise BadRequest(f"params.{k}: expected a finite number, got {v!r}")
        values = {k: float(v) for k, v in params.items()}
        if self.geographic:
            return TaskRequest.at(template, self.map.frame.from_plane(x, y), values)
        return TaskRequest(template, (x, y), values)

    def _where(self, body: Mapping[str, Any], base: TaskRequest | None) -> tuple[float, float]:
        """The target in local metres: ``lat``/``lon`` (degrees) or ``x``/``y`` (metres),
        refused with the reason when it is outside the operating area."""
        if "lat" in body or "lon" in body:
            lat, lon = body.get("lat"), body.get("lon")
            for name, v in (("lat", lat), ("lon", lon)):
                if not _number(v):
                    raise BadRequest(f"{name}: expected a finite number of degrees, got {v!r}")
            assert isinstance(lat, int | float) and isinstance(lon, int | float)
            try:
                x, y = self.map.to_local(float(lat), float(lon))
            except ValueError as exc:
                raise BadRequest(f"lat/lon: {exc}") from None
        else:
            bx, by = base.location if base else (None, None)
            vx, vy = body.get("x", bx), body.get("y", by)
            for name, v in (("x", vx), ("y", vy)):
                if not _number(v):
                    raise BadRequest(f"{name}: expected a finite number, got {v!r}")
            assert isinstance(vx, int | float) and isinstance(vy, int | float)
            x, y = float(vx), float(vy)
        why = self.map.refusal(x, y)
        if why:
            raise BadRequest(f"target: {why}")
        return x, y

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
        if self.world.retracted(group):
            return group  # retracting twice is retracting once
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
        where = self.map.plane(rec.request.x, rec.request.y)
        base = TaskRequest(rec.request.template, where, rec.request.params)
        request = self._request(body, base)
        try:
            self.binding.modify(group, request)
        except LocalProtocolError as exc:
            raise BadRequest(str(exc)) from None
        self.refresh()
        return group

    def ack(self, body: Mapping[str, Any]) -> dict[str, Any]:
        ids = body.get("alerts")
        if ids is not None and not (
            isinstance(ids, list) and all(isinstance(i, str) and i for i in ids)
        ):
            raise BadRequest("alerts: expected a list of alert ids")
        return {"acknowledged": self.world.ack(ids)}

    def answer(self, route: str, body: Mapping[str, Any], fn: Any) -> Any:
        """Run a command once per ``request_id``: a repeat gets the first answer."""
        rid = body.get("request_id")
        if rid is None:
            return fn(body)
        if not (isinstance(rid, str) and 0 < len(rid) <= 128):
            raise BadRequest("request_id: expected a string of 1..128 characters")
        key = (route, rid)
        if key in self._answers:
            return self._answers[key]
        result = fn(body)
        self._answers[key] = result
        while len(self._answers) > _REQUEST_IDS:
            self._answers.popitem(last=False)
        return result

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


def create_app(
    binding: Binding,
    *,
    push_interval: float = 0.25,
    drive: bool = True,
    options: MapOptions | None = None,
) -> Starlette:
    """The console's ASGI app over ``binding``, drawing its map as ``options`` say.

    With ``drive`` the app runs ``binding.run()`` for its lifetime (the
    simulation advancing in real time); tests that step the clock by hand
    pass ``drive=False``.
    """
    console = Console(binding, options)
    static = static_dir()

    async def page(request: Request) -> Response:
        return FileResponse(static / "index.html", media_type="text/html")

    async def state(request: Request) -> Response:
        return JSONResponse(console.snapshot())

    async def config(request: Request) -> Response:
        return JSONResponse(console.config())

    async def export(request: Request) -> Response:
        fmt = request.query_params.get("format", "")
        if fmt == "plan-vehicles":
            return JSONResponse({"vehicles": console.missions.vehicles()})
        try:
            name, media, text = console.missions.export(fmt, request.query_params.get("vehicle"))
        except BadRequest as exc:
            return _error(400, str(exc))
        except MissingPackage as exc:
            return _error(501, str(exc))
        return Response(
            text,
            media_type=media,
            headers={"content-disposition": f'attachment; filename="{name}"'},
        )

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

    def command(route: str, fn: Any) -> Any:
        async def handler(request: Request) -> Response:
            try:
                body = await _json(request)
                result = console.answer(route, body, fn)
            except BadRequest as exc:
                return _error(400, str(exc))
            except LookupError as exc:
                return _error(404, str(exc.args[0]) if exc.args else "not found")
            except MissingPackage as exc:
                return _error(501, str(exc))
            except ConsoleError as exc:
                return _error(409, str(exc))
            return JSONResponse(result if isinstance(result, dict) else {"group": result})

        return handler

    async def feed(ws: WebSocket) -> None:
        await ws.accept()
        since_timeline = 0
        try:
            while True:
                frame = console.snapshot(since_timeline)
                if frame["timeline"]:
                    since_timeline = frame["timeline"][-1]["seq"]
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
            Route("/api/config", config),
            Route("/api/state", state),
            Route("/api/templates", templates),
            Route("/api/costs", costs),
            Route("/api/export", export),
            Route("/api/inject", command("inject", console.inject), methods=["POST"]),
            Route("/api/retract", command("retract", console.retract), methods=["POST"]),
            Route("/api/modify", command("modify", console.modify), methods=["POST"]),
            Route("/api/ack", command("ack", console.ack), methods=["POST"]),
            Route("/api/control", command("control", console.control), methods=["POST"]),
            Route("/api/import", command("import", console.missions.load), methods=["POST"]),
            WebSocketRoute("/ws", feed),
            Mount("/static", StaticFiles(directory=static), name="static"),
        ],
        lifespan=lifespan,
    )
    app.state.console = console
    return app
