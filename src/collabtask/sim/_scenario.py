"""Scenario descriptions: what a simulation run contains, from a TOML file or from code.

Theory of operation
-------------------
A scenario is plain data (frozen :mod:`msgspec` structs): the team (vehicles
and operator consoles, each with an optional start time for late joiners),
the network (i.i.d. loss, delay with jitter, partitions scheduled over time),
faults (a vehicle lost or restarted at a time), the operators' actions
(inject, retract, modify a task at a time), node configuration overrides and
the end time.  It carries no behaviour: :func:`collabtask.sim.run` gives it
meaning.

Files are parsed with :mod:`tomllib` and converted with
``msgspec.convert`` (typed decoding is validation), then checked for what a
type cannot say (ids unique, faults naming known vehicles, times inside the
run, ...).  Every problem becomes one :class:`ScenarioError` whose message
names the file, the field path and what was expected, e.g.
``examples/bad.toml: vehicle[2].at: expected an array of length 3, got 2``.
Array indices in field paths count from 0, in file order.

Positions.  A position is metres in the plane, an array (``at = [x, y]``,
a vehicle's ``[x, y, heading]``), as it always was; or, in a scenario that
declares an ``origin``, a WGS84 table (``at = { lat = .., lon = .. }``, a
vehicle's with ``bearing``, its true heading).  The table form is turned
into plane metres about the origin as the file is read (:func:`parse_scenario`),
so the run itself sees metres either way; the origin goes to every node,
whose wire then carries latitude and longitude (docs/geography.md).

Tests and tools build scenarios in code with the same structs, all fields but
the essential ones defaulted, and call :func:`validate_scenario` (``run``
does so too).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

import msgspec

from collabtask._compat import tomllib
from collabtask.execution import Vehicle, known_kinds
from collabtask.geo import Frame, GeoPoint
from collabtask.tasks import TaskLibrary

__all__ = [
    "Fault",
    "Injection",
    "Modification",
    "Network",
    "Operator",
    "Partition",
    "Retraction",
    "Scenario",
    "ScenarioError",
    "load_scenario",
    "parse_scenario",
    "validate_scenario",
]

NonNegative = Annotated[float, msgspec.Meta(ge=0.0)]
Probability = Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]
NodeId = Annotated[str, msgspec.Meta(min_length=1, max_length=64)]
Params = dict[str, float]


class ScenarioError(ValueError):
    """A scenario file or struct is malformed; the message names file, field and expectation."""


class Partition(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A network partition: while ``start <= t < end`` no message crosses between groups.

    Nodes named in no group form one more implicit group together.
    """

    start: NonNegative
    """Mission time (s) the partition begins (inclusive)."""
    end: NonNegative
    """Mission time (s) it heals (exclusive)."""
    groups: tuple[tuple[NodeId, ...], ...]
    """Sets of node ids that can talk among themselves."""


class Network(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The fake radio: every copy of every message is lost or delayed independently."""

    loss: Probability = 0.0
    """Probability that one copy (one receiver of a broadcast) is lost."""
    delay: NonNegative = 0.01
    """Minimum one-way delay (s)."""
    jitter: NonNegative = 0.0
    """Each copy's delay is ``delay + uniform(0, jitter)`` (copies may reorder)."""
    partitions: tuple[Partition, ...] = ()


class Operator(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """An operator console: a CTM node with no bidder and no executor."""

    id: NodeId
    start: NonNegative = 0.0


class Fault(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A vehicle (or console) ``lost`` (its node stops) or ``restart``-ed (a fresh node)."""

    type: Literal["lost", "restart"]
    vehicle: NodeId
    """Id of the vehicle (or operator) concerned."""
    time: NonNegative


class Injection(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """An operator injects a task (the paper's Figure 1a)."""

    time: NonNegative
    operator: NodeId
    template: str
    """Task template name (from the task library), e.g. ``"three-phase"``."""
    at: tuple[float, float]
    """Target location (x, y) in metres."""
    params: Params = {}
    name: str = ""
    """Label that retractions and modifications refer to; defaults to ``inject[i]``."""


class Retraction(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """An operator withdraws a task it injected."""

    time: NonNegative
    operator: NodeId
    task: str
    """The injection's ``name``."""


class Modification(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """An operator changes a task it injected; unset fields keep the injection's values."""

    time: NonNegative
    operator: NodeId
    task: str
    template: str | None = None
    at: tuple[float, float] | None = None
    params: Params | None = None


# --- hostile peers and authentication (issue 8; used by _hostile.py) ---


class Security(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """``[security]``: ``auth = true`` gives every node an Ed25519 key and the team roster."""

    auth: bool = False
    """Sign and verify every message (keys derived from the seed, in memory)."""
    window: Annotated[float, msgspec.Meta(gt=0.0)] = 30.0
    """Freshness window (s) of the authenticator."""


class Hostile(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """``[[hostile]]``: an attacker on the radio (see docs/security.md)."""

    type: Literal["spoofer", "replayer", "flooder", "malformed", "mutator"]
    """``spoofer``: no key, claims ``impersonate``'s id; ``replayer``: re-sends captured
    traffic; ``flooder``/``malformed``: a keyed member sending junk or mutated datagrams;
    ``mutator``: no key, re-sends bit-flipped captured datagrams under its own id."""
    id: NodeId
    """The attacker's own radio id (a flooder's or malformed member's roster id)."""
    start: NonNegative = 0.0
    end: NonNegative | None = None
    """Stops at this time (default: the end of the run)."""
    rate: Annotated[float, msgspec.Meta(gt=0.0, le=1000.0)] = 1.0
    """Transmissions per second (each a broadcast)."""
    impersonate: str = ""
    """The member a spoofer claims to be (default: the first vehicle)."""
    member: bool = True
    """``malformed`` only: false makes it an outsider without a roster key, whose
    mutations are never re-signed (the soak's ``--hostile`` attacker)."""


# --- end hostile peers and authentication ---


class Scenario(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A whole simulation run: team, network, faults, actions and end time."""

    name: str = "scenario"
    description: str = ""
    duration: Annotated[float, msgspec.Meta(gt=0.0)]
    """Mission time (s) at which the run ends."""
    seed: int = 0
    """Default seed (``run`` and ``collabtask sim --seed`` may override it)."""
    origin: GeoPoint | None = None
    """The team's declared origin (WGS84): the plane is east-north metres about it,
    positions may be given as ``{ lat, lon }`` and targets travel as WGS84.  None:
    a local-metre scenario, run exactly as before origins existed."""
    network: Network = Network()
    config: dict[str, float | int | bool | str | list[float]] = {}
    """Overrides of :class:`collabtask.protocol.NodeConfig` fields (``t_status``, ``t_peer``...;
    ``area = [xmin, ymin, xmax, ymax]``, the operating area)."""
    vehicles: tuple[Vehicle, ...] = msgspec.field(default=(), name="vehicle")
    operators: tuple[Operator, ...] = msgspec.field(default=(), name="operator")
    faults: tuple[Fault, ...] = msgspec.field(default=(), name="fault")
    injections: tuple[Injection, ...] = msgspec.field(default=(), name="inject")
    retractions: tuple[Retraction, ...] = msgspec.field(default=(), name="retract")
    modifications: tuple[Modification, ...] = msgspec.field(default=(), name="modify")
    security: Security = Security()
    """Authentication switch (issue 8)."""
    hostiles: tuple[Hostile, ...] = msgspec.field(default=(), name="hostile")
    """Attackers on the radio (issue 8)."""

    def label(self, index: int) -> str:
        """The label of injection ``index`` (its ``name``, or ``inject[index]``)."""
        return self.injections[index].name or f"inject[{index}]"


# --------------------------------------------------------------------------- parsing

_AT_RE = re.compile(r"^(?P<msg>.*?)(?: - at `\$(?P<path>[^`]*)`)?$", re.DOTALL)

# TOML key -> struct field, for turning msgspec's paths into the file's words.
_TOML_NAMES = {"vehicles": "vehicle", "operators": "operator", "hostiles": "hostile"}


def _field_path(raw: str) -> str:
    path = raw.lstrip(".")
    return path or "(top level)"


def _humanize(msg: str) -> str:
    msg = msg.replace("`", "")
    return msg[:1].lower() + msg[1:]


def _from_validation_error(source: str, exc: msgspec.ValidationError) -> ScenarioError:
    m = _AT_RE.match(str(exc))
    assert m is not None  # the pattern matches every string
    path = _field_path(m.group("path") or "")
    msg = _humanize(m.group("msg"))
    if "[...]" in path:
        # msgspec does not name the key of a bad dict value; say which table.
        path, _, rest = path.partition("[...]")
        path += rest
        msg = f"every value must match: {msg}"
    for pattern, replacement in (
        (r"object contains unknown field (\S+)", "unknown field"),
        (r"object missing required field (\S+)", "missing required field"),
    ):
        m2 = re.match(pattern, msg)
        if m2:
            field = m2.group(1)
            path = field if path == "(top level)" else f"{path}.{field}"
            msg = replacement
    if msg.startswith("invalid enum value") and path.endswith(".type"):
        msg = f"expected 'lost' or 'restart', got {msg.removeprefix('invalid enum value ')}"
    msg = re.sub(r"\bfloat\b", "a number", msg)
    msg = re.sub(r"\bstr\b", "a string", msg)
    msg = re.sub(r"\bint\b", "an integer", msg)
    msg = re.sub(r"\bexpected array\b", "expected an array", msg)
    msg = re.sub(r"\bexpected object\b", "expected a table", msg)
    msg = re.sub(r"\bgot object\b", "got a table", msg)
    msg = re.sub(r"\bgot array\b", "got an array", msg)
    return ScenarioError(f"{source}: {path}: {msg}")


def parse_scenario(
    data: Mapping[str, Any], *, source: str = "<scenario>", library: TaskLibrary | None = None
) -> Scenario:
    """Convert decoded TOML (a mapping) into a validated :class:`Scenario`.

    Templates are checked against ``library`` (default: the packaged one).
    Geographic positions are turned into plane metres about ``origin``.
    """
    data = _plane_positions(data, source)
    try:
        scenario = msgspec.convert(dict(data), Scenario, strict=False)
    except msgspec.ValidationError as exc:
        raise _from_validation_error(source, exc) from None
    validate_scenario(scenario, source=source, library=library)
    return scenario


def load_scenario(path: str | Path, *, library: TaskLibrary | None = None) -> Scenario:
    """Read, convert and validate the TOML scenario file at ``path`` (templates from ``library``)."""
    p = Path(path)
    source = str(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{source}: no such file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{source}: is a directory, expected a TOML file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{source}: cannot read: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: invalid TOML: {exc}") from None
    return parse_scenario(data, source=source, library=library)


# --------------------------------------------------------------------------- positions

_GEO_KEYS = {"vehicle": ("lat", "lon", "alt", "bearing"), "inject": ("lat", "lon", "alt")}
_GEO_KEYS["modify"] = _GEO_KEYS["inject"]


def _origin(data: Mapping[str, Any], source: str) -> Frame | None:
    raw = data.get("origin")
    if raw is None:
        return None
    if not isinstance(raw, Mapping):
        raise ScenarioError(f"{source}: origin: expected a table {{ lat, lon, alt }}, got {raw!r}")
    point = _geo_table(raw, source, "origin", ("lat", "lon", "alt"))
    return Frame(GeoPoint(point["lat"], point["lon"], point.get("alt", 0.0)))


def _geo_table(
    raw: Mapping[str, Any], source: str, path: str, keys: tuple[str, ...]
) -> dict[str, float]:
    """A ``{ lat, lon, ... }`` table checked key by key (errors name the key)."""
    out: dict[str, float] = {}
    for key, value in raw.items():
        if key not in keys:
            raise ScenarioError(
                f"{source}: {path}.{key}: unknown field (a geographic position takes "
                f"{', '.join(keys)})"
            )
        if not isinstance(value, int | float) or isinstance(value, bool):
            raise ScenarioError(f"{source}: {path}.{key}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ScenarioError(f"{source}: {path}.{key}: expected a finite number, got {value}")
        out[key] = float(value)
    required = ("lat", "lon", "bearing") if "bearing" in keys else ("lat", "lon")
    for key in required:
        if key not in out:
            raise ScenarioError(f"{source}: {path}.{key}: missing required field")
    if not -90.0 <= out["lat"] <= 90.0:
        raise ScenarioError(
            f"{source}: {path}.lat: expected a latitude in [-90, 90] degrees, got {out['lat']:g}"
        )
    if not -180.0 <= out["lon"] <= 180.0:
        raise ScenarioError(
            f"{source}: {path}.lon: expected a longitude in [-180, 180] degrees, got {out['lon']:g}"
        )
    if "bearing" in out and not 0.0 <= out["bearing"] < 360.0:
        raise ScenarioError(
            f"{source}: {path}.bearing: expected a true bearing in [0, 360) degrees, "
            f"got {out['bearing']:g}"
        )
    return out


def _plane_positions(data: Mapping[str, Any], source: str) -> Mapping[str, Any]:
    """``data`` with every ``{ lat, lon }`` position turned into plane metres about the origin."""
    frame = _origin(data, source)
    out = dict(data)
    for section, keys in _GEO_KEYS.items():
        entries = data.get(section)
        if not isinstance(entries, list):
            continue
        resolved = []
        for i, entry in enumerate(entries):
            at = entry.get("at") if isinstance(entry, Mapping) else None
            if not isinstance(at, Mapping):
                resolved.append(entry)
                continue
            path = f"{section}[{i}].at"
            if frame is None:
                raise ScenarioError(
                    f"{source}: {path}: a geographic position needs the scenario's origin "
                    "(origin = { lat = ..., lon = ... }); without one, positions are [x, y] metres"
                )
            geo = _geo_table(at, source, path, keys)
            point = GeoPoint(geo["lat"], geo["lon"], geo.get("alt", frame.origin.alt))
            east, north = frame.to_plane(point)
            plane = [east, north]
            if section == "vehicle":
                plane.append(frame.grid_heading(east, north, geo["bearing"]))
            resolved.append({**entry, "at": plane})
        out[section] = resolved
    return out


# --------------------------------------------------------------------------- semantics


def _check_finite(source: str, path: str, values: Iterable[float]) -> None:
    for v in values:
        if not math.isfinite(v):
            raise ScenarioError(f"{source}: {path}: expected finite numbers, got {v}")


def _check_time(source: str, path: str, t: float, duration: float) -> None:
    if not math.isfinite(t) or t < 0:
        raise ScenarioError(f"{source}: {path}: expected a time >= 0, got {t}")
    if t > duration:
        raise ScenarioError(
            f"{source}: {path}: expected a time within the run (<= duration {duration:g}), got {t:g}"
        )


def validate_scenario(
    scenario: Scenario, *, source: str = "<scenario>", library: TaskLibrary | None = None
) -> None:
    """Check what types cannot: unique ids, known references, times inside the run.

    Raises :class:`ScenarioError` naming ``source`` and the field.  Also
    re-checks ranges, so scenarios built in code get the same errors as files.
    Templates are looked up in ``library`` (default: the packaged one).
    """
    s = scenario
    if not math.isfinite(s.duration) or s.duration <= 0:
        raise ScenarioError(f"{source}: duration: expected a time > 0, got {s.duration}")
    net = s.network
    if not 0.0 <= net.loss <= 1.0:
        raise ScenarioError(
            f"{source}: network.loss: expected a probability in [0, 1], got {net.loss}"
        )
    for name in ("delay", "jitter"):
        v = getattr(net, name)
        if not math.isfinite(v) or v < 0:
            raise ScenarioError(f"{source}: network.{name}: expected seconds >= 0, got {v}")

    kinds = known_kinds()
    ids: dict[str, str] = {}
    for i, v in enumerate(s.vehicles):
        path = f"vehicle[{i}]"
        if v.id in ids:
            raise ScenarioError(f"{source}: {path}.id: duplicate id {v.id!r} (also {ids[v.id]})")
        ids[v.id] = path
        _check_finite(source, f"{path}.at", v.at)
        _check_time(source, f"{path}.start", v.start, s.duration)
        if v.kind not in kinds:
            raise ScenarioError(
                f"{source}: {path}.kind: unknown vehicle kind {v.kind!r} (known: {', '.join(sorted(kinds))})"
            )
        if v.speed is not None and not (math.isfinite(v.speed) and v.speed > 0):
            raise ScenarioError(f"{source}: {path}.speed: expected a speed > 0, got {v.speed}")
    operator_ids: set[str] = set()
    for i, o in enumerate(s.operators):
        path = f"operator[{i}]"
        if o.id in ids:
            raise ScenarioError(f"{source}: {path}.id: duplicate id {o.id!r} (also {ids[o.id]})")
        ids[o.id] = path
        operator_ids.add(o.id)
        _check_time(source, f"{path}.start", o.start, s.duration)

    for i, p in enumerate(net.partitions):
        path = f"network.partitions[{i}]"
        _check_time(source, f"{path}.start", p.start, math.inf)
        if not p.end > p.start:
            raise ScenarioError(
                f"{source}: {path}.end: expected a time after start ({p.start:g}), got {p.end:g}"
            )
        seen: set[str] = set()
        for g, group in enumerate(p.groups):
            for node in group:
                if node not in ids:
                    raise ScenarioError(f"{source}: {path}.groups[{g}]: unknown node {node!r}")
                if node in seen:
                    raise ScenarioError(
                        f"{source}: {path}.groups[{g}]: node {node!r} is in more than one group"
                    )
                seen.add(node)

    for i, f in enumerate(s.faults):
        path = f"fault[{i}]"
        if f.vehicle not in ids:
            raise ScenarioError(f"{source}: {path}.vehicle: unknown vehicle {f.vehicle!r}")
        _check_time(source, f"{path}.time", f.time, s.duration)

    labels: dict[str, int] = {}
    for i, inj in enumerate(s.injections):
        path = f"inject[{i}]"
        if inj.operator not in operator_ids:
            raise ScenarioError(f"{source}: {path}.operator: unknown operator {inj.operator!r}")
        _check_template(source, f"{path}.template", inj.template, library)
        _check_time(source, f"{path}.time", inj.time, s.duration)
        _check_finite(source, f"{path}.at", inj.at)
        label = s.label(i)
        if label in labels:
            raise ScenarioError(
                f"{source}: {path}.name: duplicate task name {label!r} (also inject[{labels[label]}])"
            )
        labels[label] = i

    actions: list[tuple[str, Retraction | Modification]] = [
        *((f"retract[{i}]", r) for i, r in enumerate(s.retractions)),
        *((f"modify[{i}]", m) for i, m in enumerate(s.modifications)),
    ]
    for path, act in actions:
        if act.operator not in operator_ids:
            raise ScenarioError(f"{source}: {path}.operator: unknown operator {act.operator!r}")
        _check_time(source, f"{path}.time", act.time, s.duration)
        if act.task not in labels:
            raise ScenarioError(f"{source}: {path}.task: unknown task {act.task!r}")
        inj = s.injections[labels[act.task]]
        if act.time < inj.time:
            raise ScenarioError(
                f"{source}: {path}.time: expected a time after the injection of {act.task!r} "
                f"({inj.time:g}), got {act.time:g}"
            )
        if act.operator != inj.operator:
            # The node keeps a task's issuer; another console's retraction is a
            # different protocol path (lead-side), not what a scenario means.
            raise ScenarioError(
                f"{source}: {path}.operator: task {act.task!r} was injected by "
                f"{inj.operator!r}, not {act.operator!r}"
            )
        if isinstance(act, Modification) and act.at is not None:
            _check_finite(source, f"{path}.at", act.at)
        if isinstance(act, Modification) and act.template is not None:
            _check_template(source, f"{path}.template", act.template, library)


def _check_template(source: str, path: str, name: str, library: TaskLibrary | None) -> None:
    lib = library if library is not None else TaskLibrary.default()
    if name not in lib:
        raise ScenarioError(
            f"{source}: {path}: unknown template or task kind {name!r} "
            f"(known: {', '.join(lib.names)})"
        )
