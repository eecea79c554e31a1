"""The tasking language: task kinds and composite templates loaded from TOML, and decomposition.

Theory of operation
-------------------
The paper's Section 6 asks for "an abstract tasking language ... [that]
easily support[s] new kinds of tasks"; its Section 4 shows the one composite
task it had, the three-phase mission, decomposed by the task lead into three
executable tasks (Figure 3) with mutually consistent times and deconflicted
headings.  Here both the kinds and the composites are data:

* a **kind** (``[kinds.<name>]``) says what a vehicle needs to bid
  (capabilities), which constraint axes its cost function spans (``time``
  and optionally ``heading``), what it consumes, its default ``t_peer``
  (Claim 2), priority and duration;
* a **template** (``[templates.<name>]``) lists **roles** (one executable task
  each, by kind) and **couplings** between roles: time offsets, simultaneity,
  heading separation, distinct vehicles, windows relative to injection.

Loading is three steps: ``tomllib`` parses each file; each entry is converted
into a typed msgspec struct (``_schema.py``), which checks structure and
types; then the entries of all files are merged (a later file's entry
replaces an earlier one of the same name) and checked for meaning: unknown
kinds and roles, ``lo > hi``, duplicates, empty templates, contradictory time
offsets.  Every problem found is collected and reported in one
:class:`TaskLanguageError`, each naming its file, entry and field path.

:meth:`TaskLibrary.decompose` turns a template (or a bare kind, as a one-role
template) into the executable tasks and index-based coupling constraints a
task lead solicits, on a requested grid of absolute mission times.

Everything here is pure: the only I/O is reading the TOML files on load.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, TypeVar

from collabtask._compat import tomllib
from collabtask.costs import Axis

from ._coupling import temporally_consistent
from ._errors import TaskLanguageError
from ._model import (
    Constraint,
    DistinctVehicles,
    ExecutableTask,
    HeadingSeparation,
    TaskKind,
    TimeOffset,
    TimeWindow,
)
from ._schema import (
    DistinctSpec,
    HeadingSeparationSpec,
    KindSpec,
    OffsetSpec,
    SimultaneousSpec,
    TemplateSpec,
    WindowSpec,
    convert_entry,
    describe_value,
)

__all__ = [
    "AXIS_NAMES",
    "PARAMS",
    "Decomposition",
    "GridSpec",
    "Role",
    "TaskLibrary",
    "Template",
]

AXIS_NAMES: tuple[str, ...] = ("time", "heading")
"""The constraint axes a kind may take, in the order cost-function grids use."""

PRIORITY_LIMIT = 2**31 - 1
"""Largest task priority (priorities are 32-bit on the wire)."""

PARAMS: Mapping[str, str] = MappingProxyType(
    {
        "priority": "priority of every task (an integer), overriding role, template and kind",
        "t_peer": "seconds a peer waits for a status report (> 0), for every task",
        "duration": "seconds each vehicle stays busy after its performance time (>= 0)",
        "deadline": "seconds after injection by which every task is performed (> 0)",
        "not_before": "seconds after injection before which no task is performed (>= 0); "
        "with deadline, a time window",
    }
)
"""Keys :meth:`TaskLibrary.decompose` accepts in ``params``, with their meaning."""

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
_NAME_RULE = "1-64 letters, digits, '-', '_' or '.', starting with a letter or digit"
_DEFAULT_DIR = Path(__file__).resolve().parent.parent / "data" / "tasks"
# Tolerance when rounding times onto the grid: keeps 15.0 / 5.0 from becoming 4 steps.
_EPS = 1e-9

T = TypeVar("T")


# ---------------------------------------------------------------------------
# Public value types


@dataclass(frozen=True, slots=True)
class GridSpec:
    """The constraint grid a task lead requests cost functions on (paper Section 3).

    The paper samples performance time every 5 s from 0 to 100 s (21 samples)
    and approach heading every 45 degrees (8 samples): 336 bytes at 2 bytes
    per sample, one UDP datagram.
    """

    time_horizon: float = 100.0
    """Seconds covered by the time axis (at least; templates may ask for more)."""
    time_step: float = 5.0
    """Seconds between time samples (> 0)."""
    heading_step: float = 45.0
    """Degrees between heading samples; must divide 360."""
    lead_time: float = 0.0
    """Seconds after ``now`` before the first time sample (e.g. bidding latency)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.time_horizon) and self.time_horizon >= 0):
            raise TaskLanguageError(
                f"grid time_horizon: expected a finite number >= 0, got {self.time_horizon!r}"
            )
        if not (math.isfinite(self.time_step) and self.time_step > 0):
            raise TaskLanguageError(
                f"grid time_step: expected a finite number > 0, got {self.time_step!r}"
            )
        if not (math.isfinite(self.lead_time) and self.lead_time >= 0):
            raise TaskLanguageError(
                f"grid lead_time: expected a finite number >= 0, got {self.lead_time!r}"
            )
        if not (
            math.isfinite(self.heading_step)
            and 0 < self.heading_step <= 360
            and math.isclose(round(360 / self.heading_step) * self.heading_step, 360)
        ):
            raise TaskLanguageError(
                f"grid heading_step: expected a number of degrees dividing 360, got {self.heading_step!r}"
            )


@dataclass(frozen=True, slots=True)
class Role:
    """One executable task of a template: a role name and the kind that fills it."""

    name: str
    """Role name, unique in its template (becomes :attr:`ExecutableTask.name`)."""
    kind: str
    """Name of the :class:`TaskKind`."""
    description: str = ""
    priority: int | None = None
    """Overrides the template's and kind's priority when set."""
    t_peer: float | None = None
    """Overrides the kind's ``t_peer`` when set."""
    duration: float | None = None
    """Overrides the kind's duration when set."""


@dataclass(frozen=True, slots=True)
class Template:
    """A composite task: roles and the coupling constraints between them.

    ``constraints`` use role indices (positions in ``roles``).  Their
    :class:`TimeWindow` bounds are *relative to injection* (seconds after
    ``now``); :meth:`TaskLibrary.decompose` makes them absolute.  A template's
    ``deadline`` is already folded into ``constraints`` as windows
    ``[0, deadline]`` on every role.
    """

    name: str
    roles: tuple[Role, ...]
    constraints: tuple[Constraint, ...] = ()
    description: str = ""
    horizon: float | None = None
    """Seconds the time grid must cover at least (default: the grid's own horizon)."""
    deadline: float | None = None
    """Seconds after injection by which every role is performed (``None``: no deadline)."""
    priority: int | None = None
    """Priority for every role without its own (default: each kind's)."""
    source: str = ""
    """The file that defined it (for the implicit one-role template of a kind: the kind's file)."""

    @property
    def role_names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.roles)

    def role_index(self, name: str) -> int:
        """Position of role ``name`` (TaskLanguageError if absent)."""
        for i, r in enumerate(self.roles):
            if r.name == name:
                return i
        raise TaskLanguageError(
            f'template "{self.name}" has no role "{name}" (roles: {", ".join(self.role_names)})'
        )


@dataclass(frozen=True, slots=True)
class Decomposition:
    """A template instantiated at a location and time: what a task lead solicits (Figure 3)."""

    template: str
    """Name of the template (or kind) decomposed."""
    tasks: tuple[ExecutableTask, ...]
    """One executable task per role, in role order; ``name`` is the role."""
    constraints: tuple[Constraint, ...]
    """Coupling constraints by index into ``tasks``; time windows are absolute."""

    def index(self, role: str) -> int:
        """Index in ``tasks`` of the task for ``role`` (TaskLanguageError if absent)."""
        for i, t in enumerate(self.tasks):
            if t.name == role:
                return i
        raise TaskLanguageError(f'decomposition of "{self.template}" has no role "{role}"')


# ---------------------------------------------------------------------------
# The library


class TaskLibrary:
    """An immutable set of task kinds and templates, usually loaded from TOML files.

    >>> lib = TaskLibrary.default()
    >>> d = lib.decompose("three-phase", (31.8, 27.9), now=0.0)
    >>> [t.name for t in d.tasks]
    ['verify', 'act', 'assess']
    """

    __slots__ = ("_documents", "_kind_sources", "_kinds", "_templates")

    def __init__(
        self,
        kinds: Mapping[str, TaskKind],
        templates: Mapping[str, Template] | None = None,
        *,
        _documents: tuple[tuple[str, dict[str, Any]], ...] = (),
        _kind_sources: Mapping[str, str] | None = None,
    ) -> None:
        """A library of already-built kinds and templates (most callers use :meth:`load`)."""
        templates = dict(templates or {})
        problems = []
        for t in templates.values():
            for i, r in enumerate(t.roles):
                if r.kind not in kinds:
                    problems.append(f'template "{t.name}" roles[{i}].kind: unknown kind "{r.kind}"')
        clash = sorted(set(kinds) & set(templates))
        problems += [f'template "{n}": name already used by a kind' for n in clash]
        if problems:
            raise TaskLanguageError(problems)
        self._kinds: Mapping[str, TaskKind] = MappingProxyType(dict(kinds))
        self._templates: Mapping[str, Template] = MappingProxyType(templates)
        self._documents = _documents
        self._kind_sources: Mapping[str, str] = MappingProxyType(dict(_kind_sources or {}))

    # -- construction -------------------------------------------------------

    @classmethod
    def default(cls) -> TaskLibrary:
        """The library shipped in ``collabtask/data/tasks/*.toml`` (loaded once, then cached)."""
        return _default_library()

    @classmethod
    def load(cls, *paths: str | Path) -> TaskLibrary:
        """Load TOML files, or directories of ``*.toml`` (sorted by name), in order.

        A later file's kind or template replaces an earlier one of the same
        name; templates may use kinds from any of the files.
        """
        return cls._from_documents(_read_documents(paths))

    def extended(self, *paths: str | Path) -> TaskLibrary:
        """This library plus the files or directories ``paths`` (which add or override)."""
        return self._from_documents(self._documents + _read_documents(paths))

    @classmethod
    def _from_documents(cls, documents: tuple[tuple[str, dict[str, Any]], ...]) -> TaskLibrary:
        kinds, templates, kind_sources = _build(documents)
        return cls(kinds, templates, _documents=documents, _kind_sources=kind_sources)

    # -- lookup -------------------------------------------------------------

    @property
    def kinds(self) -> Mapping[str, TaskKind]:
        """Every kind by name (read-only)."""
        return self._kinds

    @property
    def templates(self) -> Mapping[str, Template]:
        """Every declared composite template by name (read-only).

        Kinds are injectable too (as one-role templates) but are not listed
        here; :attr:`names` lists everything injectable.
        """
        return self._templates

    @property
    def names(self) -> tuple[str, ...]:
        """Every injectable name: templates, then kinds, each sorted."""
        return tuple(sorted(self._templates)) + tuple(sorted(self._kinds))

    @property
    def sources(self) -> tuple[str, ...]:
        """The files this library was loaded from, in load order."""
        return tuple(label for label, _ in self._documents)

    def kind(self, name: str) -> TaskKind:
        """The kind called ``name`` (TaskLanguageError if unknown)."""
        try:
            return self._kinds[name]
        except KeyError:
            raise TaskLanguageError(
                f'unknown task kind "{name}" (known: {", ".join(sorted(self._kinds))})'
            ) from None

    def template(self, name: str) -> Template:
        """The template called ``name``; a kind's name gives its one-role template.

        The one-role template of kind ``k`` has a single role named ``k`` and
        no constraints, so a single executable task can be injected directly.
        """
        if (t := self._templates.get(name)) is not None:
            return t
        if name in self._kinds:
            return Template(
                name=name,
                roles=(Role(name=name, kind=name),),
                description=self._kinds[name].description,
                source=self._kind_sources.get(name, ""),
            )
        raise TaskLanguageError(
            f'unknown task "{name}" (templates: {", ".join(sorted(self._templates))}; '
            f"kinds: {', '.join(sorted(self._kinds))})"
        )

    def __contains__(self, name: object) -> bool:
        return name in self._templates or name in self._kinds

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __repr__(self) -> str:
        return f"TaskLibrary({len(self._kinds)} kinds, {len(self._templates)} templates)"

    # -- decomposition ------------------------------------------------------

    def decompose(
        self,
        name: str,
        location: tuple[float, float],
        *,
        now: float,
        grid: GridSpec = GridSpec(),  # frozen, so one shared default is safe
        params: Mapping[str, float] | None = None,
    ) -> Decomposition:
        """Decompose task ``name`` at ``location`` injected at ``now`` (the task lead's job, Section 4).

        Each role becomes an :class:`ExecutableTask` with the kind's
        capabilities and consumables and these axes:

        * ``time``: absolute mission seconds every ``grid.time_step``.  The
          first sample is ``now + grid.lead_time`` rounded *up* to a multiple
          of ``time_step``, so every solicitation samples the same global
          instants (0, 5, 10, ... with the default grid) whatever ``now`` is;
          the axis then covers at least ``max(grid.time_horizon,
          template.horizon)`` seconds: with the default grid and ``now = 0``,
          0..100 s, 21 samples, as in the paper.
        * ``heading``: periodic, every ``grid.heading_step`` degrees from 0,
          if the kind takes headings (8 samples by default).

        ``params`` (keys in :data:`PARAMS`) override priority, ``t_peer`` and
        duration of every task and may add a window (``not_before`` and/or
        ``deadline``) on every task.  The template's
        coupling constraints come out by task index, windows made absolute.
        """
        template = self.template(name)
        p = _check_params(params)
        if not (len(location) == 2 and all(_is_number(v) and math.isfinite(v) for v in location)):
            raise TaskLanguageError(
                f"location: expected two finite numbers (x, y), got {location!r}"
            )
        if not (_is_number(now) and math.isfinite(now)):
            raise TaskLanguageError(f"now: expected a finite number, got {now!r}")
        loc = (float(location[0]), float(location[1]))

        time_axis = _time_axis(now, grid, template.horizon)
        heading_axis = Axis.heading(grid.heading_step)
        tasks = []
        for role in template.roles:
            kind = self._kinds[role.kind]
            axes = tuple(time_axis if a == "time" else heading_axis for a in kind.axes)
            priority = _first(p.get("priority"), role.priority, template.priority, kind.priority)
            tasks.append(
                ExecutableTask(
                    kind=kind.name,
                    location=loc,
                    axes=axes,
                    capabilities=kind.capabilities,
                    consumes=kind.consumes,
                    priority=int(priority),
                    t_peer=float(_first(p.get("t_peer"), role.t_peer, kind.t_peer)),
                    duration=float(_first(p.get("duration"), role.duration, kind.duration)),
                    name=role.name,
                )
            )
        constraints: list[Constraint] = [
            TimeWindow(c.task, now + c.lo, now + c.hi) if isinstance(c, TimeWindow) else c
            for c in template.constraints
        ]
        if "deadline" in p or "not_before" in p:
            # The window every role of the mission must fall in: [not_before, deadline]
            # after the injection, open-ended without a deadline.
            lo = now + p.get("not_before", 0.0)
            hi = now + p["deadline"] if "deadline" in p else math.inf
            constraints += [TimeWindow(i, lo, hi) for i in range(len(tasks))]
        return Decomposition(template.name, tuple(tasks), tuple(constraints))


@functools.cache
def _default_library() -> TaskLibrary:
    return TaskLibrary.load(_DEFAULT_DIR)


def _first(*values: T | None) -> T:
    for v in values:
        if v is not None:
            return v
    raise AssertionError("the last value is always set")


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _check_params(params: Mapping[str, float] | None) -> dict[str, float]:
    out: dict[str, float] = {}
    problems = []
    for key, value in (params or {}).items():
        if key not in PARAMS:
            problems.append(
                f'params: unknown parameter "{key}" (expected one of: {", ".join(PARAMS)})'
            )
            continue
        ok = _is_number(value) and math.isfinite(value)
        if key == "priority":
            # Priorities travel as 32-bit integers in every message about the task.
            ok = ok and float(value).is_integer() and abs(value) <= PRIORITY_LIMIT
            want = f"an integer between -{PRIORITY_LIMIT} and {PRIORITY_LIMIT}"
        elif key in ("duration", "not_before"):
            ok = ok and value >= 0
            want = "a finite number >= 0"
        else:
            ok = ok and value > 0
            want = "a finite number > 0"
        if ok:
            out[key] = float(value)
        else:
            problems.append(f"params.{key}: expected {want}, got {value!r}")
    if "not_before" in out and "deadline" in out and out["not_before"] >= out["deadline"]:
        problems.append(
            f"params.not_before: {out['not_before']:g} s leaves no time before the deadline "
            f"({out['deadline']:g} s)"
        )
    if problems:
        raise TaskLanguageError(problems)
    return out


def _time_axis(now: float, grid: GridSpec, template_horizon: float | None) -> Axis:
    step = grid.time_step
    origin = now + grid.lead_time
    # Round the first sample up onto the global lattice k * step (see decompose).
    start = math.ceil(origin / step - _EPS) * step
    horizon = max(grid.time_horizon, template_horizon or 0.0)
    # Round the horizon up to whole steps so the axis covers it.  The count is
    # computed here, not by Axis.time, whose (stop - start) / step loses
    # precision when start is a large mission time.
    steps = math.ceil(horizon / step - _EPS)
    return Axis("time", start, step, steps + 1, periodic=False)


# ---------------------------------------------------------------------------
# Loading


def _read_documents(paths: Sequence[str | Path]) -> tuple[tuple[str, dict[str, Any]], ...]:
    files: list[Path] = []
    problems: list[str] = []
    for raw in paths:
        path = Path(raw)
        if path.is_dir():
            files += sorted(p for p in path.glob("*.toml") if p.is_file())
        else:
            files.append(path)
    documents = []
    for path in files:
        label = str(path)
        try:
            text = path.read_bytes().decode("utf-8")
        except OSError as exc:
            problems.append(f"{label}: cannot read: {exc.strerror or exc}")
            continue
        except UnicodeDecodeError as exc:
            problems.append(f"{label}: not UTF-8 text: {exc.reason} at byte {exc.start}")
            continue
        try:
            documents.append((label, tomllib.loads(text)))
        except tomllib.TOMLDecodeError as exc:
            problems.append(f"{label}: invalid TOML: {exc}")
    if problems:
        raise TaskLanguageError(problems)
    return tuple(documents)


def _build(
    documents: Sequence[tuple[str, dict[str, Any]]],
) -> tuple[dict[str, TaskKind], dict[str, Template], dict[str, str]]:
    problems: list[str] = []
    kind_entries: dict[str, tuple[str, object]] = {}
    template_entries: dict[str, tuple[str, object]] = {}
    for label, doc in documents:
        for key, value in doc.items():
            if key not in ("kinds", "templates"):
                problems.append(
                    f'{label}: unknown top-level table "{key}" (expected "kinds" or "templates")'
                )
            elif not isinstance(value, dict):
                problems.append(f"{label}: {key}: expected a table, got {describe_value(value)}")
            else:
                target = kind_entries if key == "kinds" else template_entries
                for name, entry in value.items():
                    target[name] = (label, entry)

    kinds: dict[str, TaskKind] = {}
    kind_sources: dict[str, str] = {}
    for name, (label, entry) in kind_entries.items():
        where = f'{label}: kind "{name}"'
        spec = convert_entry(entry, KindSpec, where)
        if isinstance(spec, str):
            problems.append(spec)
            continue
        kind = _build_kind(name, spec, where, problems)
        if kind is not None:
            kinds[name] = kind
            kind_sources[name] = label

    templates: dict[str, Template] = {}
    for name, (label, entry) in template_entries.items():
        where = f'{label}: template "{name}"'
        tspec = convert_entry(entry, TemplateSpec, where)
        if isinstance(tspec, str):
            problems.append(tspec)
            continue
        if name in kind_entries:
            problems.append(
                f'{where}: name already used by kind "{name}" in {kind_entries[name][0]} '
                "(a kind is injectable by its own name)"
            )
            continue
        template = _build_template(name, tspec, label, where, kind_entries, kinds, problems)
        if template is not None:
            templates[name] = template
    if problems:
        raise TaskLanguageError(problems)
    return kinds, templates, kind_sources


def _check_name(name: str, where: str, problems: list[str]) -> bool:
    if _NAME.match(name):
        return True
    problems.append(f"{where}: invalid name {describe_value(name)} (expected {_NAME_RULE})")
    return False


def _check_finite(value: float | None, field: str, where: str, problems: list[str]) -> bool:
    if value is None or math.isfinite(value):
        return True
    problems.append(f"{where} {field}: expected a finite number, got {describe_value(value)}")
    return False


def _build_kind(name: str, spec: KindSpec, where: str, problems: list[str]) -> TaskKind | None:
    before = len(problems)
    _check_name(name, where, problems)
    seen: set[str] = set()
    for i, axis in enumerate(spec.axes):
        if axis not in AXIS_NAMES:
            problems.append(
                f'{where} axes[{i}]: expected "time" or "heading", got {describe_value(axis)}'
            )
        elif axis in seen:
            problems.append(f'{where} axes[{i}]: duplicate axis "{axis}"')
        seen.add(axis)
    if "time" not in spec.axes:
        # Every executable task has a performance time: the award carries it,
        # peers monitor against it and couplings relate tasks through it.
        problems.append(f'{where} axes: must include "time", got {spec.axes!r}')
    consumes: dict[str, float] = {}
    for item, amount in spec.consumes.items():
        if not (_is_number(amount) and math.isfinite(amount) and amount >= 0):
            problems.append(
                f"{where} consumes.{item}: expected a finite number >= 0, got {describe_value(amount)}"
            )
        else:
            consumes[item] = float(amount)
    _check_finite(spec.t_peer, "t_peer", where, problems)
    _check_finite(spec.duration, "duration", where, problems)
    if len(problems) > before:
        return None
    return TaskKind(
        name=name,
        capabilities=frozenset(spec.capabilities),
        axes=tuple(a for a in AXIS_NAMES if a in spec.axes),
        consumes=MappingProxyType(consumes),
        t_peer=float(spec.t_peer),
        priority=spec.priority,
        duration=float(spec.duration),
        description=spec.description,
    )


def _build_template(
    name: str,
    spec: TemplateSpec,
    label: str,
    where: str,
    kind_entries: Mapping[str, tuple[str, object]],
    kinds: Mapping[str, TaskKind],
    problems: list[str],
) -> Template | None:
    before = len(problems)
    _check_name(name, where, problems)
    if not spec.roles:
        problems.append(f"{where} roles: expected at least one role, got none")
    index: dict[str, int] = {}
    for i, r in enumerate(spec.roles):
        _check_name(r.name, f"{where} roles[{i}].name", problems)
        if r.name in index:
            problems.append(
                f'{where} roles[{i}].name: duplicate role "{r.name}" (also roles[{index[r.name]}])'
            )
        else:
            index[r.name] = i
        if r.kind not in kind_entries:
            problems.append(
                f'{where} roles[{i}].kind: unknown kind "{r.kind}" (known: {", ".join(sorted(kind_entries))})'
            )
        _check_finite(r.t_peer, f"roles[{i}].t_peer", where, problems)
        _check_finite(r.duration, f"roles[{i}].duration", where, problems)
    _check_finite(spec.horizon, "horizon", where, problems)
    _check_finite(spec.deadline, "deadline", where, problems)
    if len(problems) > before:
        # Couplings name roles: checking them against a broken role list only adds noise.
        return None

    constraints: list[Constraint] = []
    for i, c in enumerate(spec.coupling):
        at = f"{where} coupling[{i}]"
        constraints += _build_coupling(c, at, index, spec, kinds, problems)
    if spec.deadline is not None:
        constraints += [TimeWindow(i, 0.0, spec.deadline) for i in range(len(spec.roles))]
    if len(problems) > before:
        return None
    if not temporally_consistent(len(spec.roles), constraints):
        problems.append(
            f"{where} coupling: the time offsets and windows contradict each other "
            "(no performance times satisfy all of them)"
        )
        return None
    return Template(
        name=name,
        roles=tuple(
            Role(r.name, r.kind, r.description, r.priority, r.t_peer, r.duration)
            for r in spec.roles
        ),
        constraints=tuple(constraints),
        description=spec.description,
        horizon=spec.horizon,
        deadline=spec.deadline,
        priority=spec.priority,
        source=label,
    )


def _role_list(
    roles: list[str] | None,
    at: str,
    index: Mapping[str, int],
    problems: list[str],
    *,
    minimum: int,
) -> list[int] | None:
    """Indices of the named roles (``None`` means every role); ``None`` on any problem."""
    if roles is None:
        return list(index.values())
    before = len(problems)
    if len(roles) < minimum:
        problems.append(f"{at}.roles: expected at least {minimum} roles, got {len(roles)}")
    out: list[int] = []
    for j, r in enumerate(roles):
        if r not in index:
            problems.append(f'{at}.roles[{j}]: unknown role "{r}" (roles: {", ".join(index)})')
        elif index[r] in out:
            problems.append(f'{at}.roles[{j}]: role "{r}" listed twice')
        else:
            out.append(index[r])
    return out if len(problems) == before else None


def _check_interval(lo: float, hi: float, at: str, problems: list[str]) -> bool:
    ok = _check_finite(lo, "lo", at, problems) & _check_finite(hi, "hi", at, problems)
    if ok and lo > hi:
        problems.append(f"{at}.lo: expected a number <= hi ({hi:g}), got {lo:g}")
        return False
    return ok


def _build_coupling(
    c: OffsetSpec | SimultaneousSpec | HeadingSeparationSpec | DistinctSpec | WindowSpec,
    at: str,
    index: Mapping[str, int],
    spec: TemplateSpec,
    kinds: Mapping[str, TaskKind],
    problems: list[str],
) -> list[Constraint]:
    if isinstance(c, OffsetSpec):
        before = len(problems)
        for field in ("first", "second"):
            role = getattr(c, field)
            if role not in index:
                problems.append(f'{at}.{field}: unknown role "{role}" (roles: {", ".join(index)})')
        if c.first == c.second:
            problems.append(f'{at}.second: must differ from first, got "{c.second}" twice')
        _check_interval(c.lo, c.hi, at, problems)
        if len(problems) > before:
            return []
        return [TimeOffset(index[c.first], index[c.second], float(c.lo), float(c.hi))]
    if isinstance(c, SimultaneousSpec):
        idx = _role_list(c.roles, at, index, problems, minimum=2)
        if idx is None:
            return []
        w = float(c.within)
        return [TimeOffset(a, b, -w, w) for n, a in enumerate(idx) for b in idx[n + 1 :]]
    if isinstance(c, HeadingSeparationSpec):
        idx = _role_list(c.roles, at, index, problems, minimum=2)
        if idx is None:
            return []
        bad = False
        for j, i in enumerate(idx):
            kind = kinds.get(spec.roles[i].kind)
            if kind is not None and "heading" not in kind.axes:
                problems.append(
                    f'{at}.roles[{j}]: role "{spec.roles[i].name}" has kind "{kind.name}", '
                    "which takes no heading axis"
                )
                bad = True
        if bad:
            return []
        return [
            HeadingSeparation(a, b, float(c.min_deg))
            for n, a in enumerate(idx)
            for b in idx[n + 1 :]
        ]
    if isinstance(c, DistinctSpec):
        idx = _role_list(c.roles, at, index, problems, minimum=2)
        return [DistinctVehicles(tuple(idx))] if idx is not None and len(idx) >= 2 else []
    # WindowSpec
    before = len(problems)
    idx = _role_list(c.roles, at, index, problems, minimum=1)
    _check_interval(c.lo, c.hi, at, problems)
    if idx is None or len(problems) > before:
        return []
    return [TimeWindow(i, float(c.lo), float(c.hi)) for i in idx]
