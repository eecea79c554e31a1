"""Read a mission file whole: its format, its missions, checked against the task library.

A file is validated completely before the caller injects anything: every
row or feature becomes a :class:`MissionRequest`, a :class:`MissionFileError`
naming its line (CSV) or feature index (GeoJSON), or -- for a FIRMS row
below the confidence asked -- a :class:`FilteredRow`.  Template names and
parameters are checked here with the task library's own decomposition (the
check a task lead will make), so a mission the team would refuse is a bad
row now, not a failure after half the file went out.

A file that yields no mission and has at least one bad row fails as a
whole (:class:`MissionFileError`); so does a problem of the whole file (not
JSON, no FIRMS header, a required column missing).

Only :func:`read_missions` reads a file (the one it is given); the rest is
pure.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path, PurePath

from collabtask.tasks import PARAMS, TaskLanguageError, TaskLibrary

from ._firms import FIRMS_TEMPLATE, Confidence, confidence_threshold, parse_firms
from ._geojson import parse_geojson
from ._model import FilteredRow, MissionBatch, MissionFileError, MissionRequest

__all__ = ["DEFAULT_MIN_CONFIDENCE", "parse_missions", "read_missions"]

DEFAULT_MIN_CONFIDENCE = "nominal"
"""FIRMS rows of low confidence are left out unless asked for (they are often false alarms)."""

_GEOJSON_SUFFIXES = (".geojson", ".json")
_CSV_SUFFIXES = (".csv", ".txt")
_MAX_LISTED = 5


def read_missions(
    path: str | Path,
    *,
    min_confidence: str | float | Confidence = DEFAULT_MIN_CONFIDENCE,
    library: TaskLibrary | None = None,
    template: str | None = None,
    params: Mapping[str, float] | None = None,
) -> MissionBatch:
    """The missions of the file at ``path`` (see :func:`parse_missions`)."""
    label = str(path)
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise MissionFileError(label, "no such file") from None
    except IsADirectoryError:
        raise MissionFileError(label, "is a directory, expected a mission file") from None
    except OSError as exc:
        raise MissionFileError(label, f"cannot read: {exc.strerror or exc}") from None
    return parse_missions(
        data,
        filename=label,
        min_confidence=min_confidence,
        library=library,
        template=template,
        params=params,
    )


def parse_missions(
    text: str | bytes,
    *,
    filename: str,
    min_confidence: str | float | Confidence = DEFAULT_MIN_CONFIDENCE,
    library: TaskLibrary | None = None,
    template: str | None = None,
    params: Mapping[str, float] | None = None,
) -> MissionBatch:
    """The missions of a GeoJSON or FIRMS CSV document held in memory.

    The format follows ``filename``'s suffix (``.geojson``/``.json``,
    ``.csv``/``.txt``), else the content (a ``{`` first is GeoJSON).
    ``template`` is the template of FIRMS rows (default
    ``wildfire-hotspot``) and of GeoJSON features that name none;
    ``params`` are parameters every mission gets unless it sets its own.
    ``min_confidence`` filters FIRMS rows: a class (``low``, ``nominal``,
    ``high`` or ``l``/``n``/``h``) or a percentage.
    """
    lib = library if library is not None else TaskLibrary.default()
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise MissionFileError(
                filename, f"not UTF-8 text: {exc.reason} at byte {exc.start}"
            ) from None
    text = text.removeprefix("\ufeff")
    try:
        threshold = confidence_threshold(min_confidence)
    except ValueError as exc:
        raise MissionFileError(filename, f"min_confidence: {exc}") from None
    if template is not None:
        _check_template(template, filename, lib)
    fmt = _format(text, filename)
    filtered: list[FilteredRow] = []
    if fmt == "geojson":
        found, bad = parse_geojson(
            text, path=filename, param_names=frozenset(PARAMS), template=template, params=params
        )
    else:
        found, bad, filtered = parse_firms(
            text,
            path=filename,
            min_confidence=threshold,
            template=template or FIRMS_TEMPLATE,
            params=params,
        )
        if not found and not bad and not filtered:
            raise MissionFileError(filename, "no data rows after the header")
    missions = []
    for m, at in found:
        problem = _task_problem(m, lib)
        if problem is None:
            missions.append(m)
        elif fmt == "geojson":
            bad.append(MissionFileError(filename, problem, feature=at))
        else:
            bad.append(MissionFileError(filename, problem, line=at))
    bad.sort(key=lambda e: (e.line or 0, e.feature or 0))
    if not missions and bad:
        listed = "; ".join(f"{e.where}: {e.message}" for e in bad[:_MAX_LISTED])
        more = f" (and {len(bad) - _MAX_LISTED} more)" if len(bad) > _MAX_LISTED else ""
        raise MissionFileError(
            filename,
            f"no valid mission, nothing to inject: {len(bad)} bad "
            f"{'row' if fmt == 'firms' else 'feature'}(s): {listed}{more}",
        )
    return MissionBatch(
        path=filename,
        format=fmt,
        missions=tuple(missions),
        skipped=tuple(bad),
        filtered=tuple(filtered),
    )


def _format(text: str, filename: str) -> str:
    suffix = PurePath(filename).suffix.lower()
    if suffix in _GEOJSON_SUFFIXES:
        return "geojson"
    if suffix in _CSV_SUFFIXES:
        return "firms"
    return "geojson" if text.lstrip().startswith("{") else "firms"


def _check_template(template: str, filename: str, lib: TaskLibrary) -> None:
    if template not in lib:
        raise MissionFileError(
            filename, f"unknown template or task kind {template!r} (known: {', '.join(lib.names)})"
        )


def _task_problem(m: MissionRequest, lib: TaskLibrary) -> str | None:
    """Why the task library refuses ``m`` (the decomposition a lead would make), or None."""
    if m.template not in lib:
        return f"unknown template or task kind {m.template!r} (known: {', '.join(lib.names)})"
    try:
        lib.decompose(m.template, (0.0, 0.0), now=0.0, params=m.params)
    except TaskLanguageError as exc:
        return "; ".join(exc.problems)
    return None
