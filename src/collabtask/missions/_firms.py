"""NASA FIRMS active-fire CSV: each detection a ``wildfire-hotspot`` mission.

FIRMS (Fire Information for Resource Management System) distributes MODIS
and VIIRS near-real-time active fire detections as CSV, one row per fire
pixel, with a header row naming the columns:

* MODIS: ``latitude, longitude, brightness, scan, track, acq_date,
  acq_time, satellite, instrument, confidence, version, bright_t31, frp,
  daynight`` -- ``confidence`` a percentage 0-100;
* VIIRS (375 m): ``latitude, longitude, bright_ti4, scan, track, acq_date,
  acq_time, satellite, instrument, confidence, version, bright_ti5, frp,
  daynight`` -- ``confidence`` a class ``l``/``n``/``h`` (low, nominal, high).

Columns are found by name (any order; extra columns such as ``type`` or
``country_id`` are ignored).  ``latitude``, ``longitude``, ``acq_date``
(``YYYY-MM-DD``), ``acq_time`` (UTC ``HHMM``, leading zeros optional) and
``confidence`` are required; ``frp`` (MW, >= 0) is checked when present,
and ``instrument``, ``satellite`` and ``frp`` go into the mission's name.

Confidence.  A MODIS percentage falls in a class as the MODIS Collection 6
user's guide draws them: low below 30, nominal 30 to 79, high 80 and above.
A threshold given as a class keeps rows of that class or better (MODIS rows
by their class); a threshold given as a number keeps MODIS rows at or above
that percentage and VIIRS rows whose class is at least the class of that
number.

Pure: parses text it is given, reads no file and no clock.
"""

from __future__ import annotations

import csv
import datetime as dt
import io
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass

from collabtask.geo import GeoPoint

from ._model import FilteredRow, MissionFileError, MissionRequest

__all__ = [
    "CONFIDENCE_CLASSES",
    "FIRMS_TEMPLATE",
    "REQUIRED_COLUMNS",
    "Confidence",
    "confidence_threshold",
    "parse_firms",
]

FIRMS_TEMPLATE = "wildfire-hotspot"
"""The template every FIRMS detection becomes (unless the caller names another)."""

REQUIRED_COLUMNS: tuple[str, ...] = ("latitude", "longitude", "acq_date", "acq_time", "confidence")

CONFIDENCE_CLASSES: tuple[str, ...] = ("low", "nominal", "high")
"""FIRMS confidence classes, worst first."""

_CLASS_OF_LETTER = {"l": "low", "n": "nominal", "h": "high"}
_MODIS_NOMINAL = 30.0
_MODIS_HIGH = 80.0
_DATE = re.compile(r"^\d{4}-\d{2}-\d{2}$")
_TIME = re.compile(r"^\d{1,4}$")


@dataclass(frozen=True, slots=True)
class Confidence:
    """A detection's confidence, or a threshold: a class, and a percentage when numeric."""

    rank: int
    """Index into :data:`CONFIDENCE_CLASSES`."""
    percent: float | None = None
    """The MODIS percentage (``None`` for a VIIRS class)."""

    @property
    def name(self) -> str:
        return CONFIDENCE_CLASSES[self.rank]

    def __str__(self) -> str:
        if self.percent is None:
            return self.name
        return f"{self.percent:g} ({self.name})"

    def meets(self, threshold: Confidence) -> bool:
        """At least ``threshold`` (see the module's rules)."""
        if self.percent is not None and threshold.percent is not None:
            return self.percent >= threshold.percent
        return self.rank >= threshold.rank


def _class_of_percent(p: float) -> int:
    return 0 if p < _MODIS_NOMINAL else 1 if p < _MODIS_HIGH else 2


def _parse_confidence(text: str) -> Confidence | None:
    t = text.strip().lower()
    if t in _CLASS_OF_LETTER:
        return Confidence(CONFIDENCE_CLASSES.index(_CLASS_OF_LETTER[t]))
    if t in CONFIDENCE_CLASSES:
        return Confidence(CONFIDENCE_CLASSES.index(t))
    try:
        p = float(t)
    except ValueError:
        return None
    if not (math.isfinite(p) and 0.0 <= p <= 100.0):
        return None
    return Confidence(_class_of_percent(p), p)


def confidence_threshold(value: str | float | Confidence) -> Confidence:
    """A threshold from ``"nominal"``, ``"n"``, ``"h"``, ``50`` or ``"50"`` (ValueError otherwise)."""
    if isinstance(value, Confidence):
        return value
    c = _parse_confidence(str(value))
    if c is None:
        raise ValueError(
            "expected a confidence class (low, nominal, high, or l, n, h) "
            f"or a percentage 0-100, got {value!r}"
        )
    return c


def parse_firms(
    text: str,
    *,
    path: str,
    min_confidence: Confidence,
    template: str = FIRMS_TEMPLATE,
    params: Mapping[str, float] | None = None,
) -> tuple[list[tuple[MissionRequest, int]], list[MissionFileError], list[FilteredRow]]:
    """The missions of a FIRMS CSV (each with its line), the bad rows and the rows filtered out.

    Raises :class:`MissionFileError` for a problem of the whole file (no
    header, a required column missing).  Template names and parameters are
    checked by the caller against the task library.
    """
    reader = csv.reader(io.StringIO(text, newline=""))
    header: list[str] | None = None
    for row in reader:
        if any(cell.strip() for cell in row):
            header = [cell.strip().lower() for cell in row]
            break
    if header is None:
        raise MissionFileError(path, "empty file: expected a FIRMS CSV header row")
    header_line = reader.line_num
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise MissionFileError(
            path,
            f"not a FIRMS active-fire CSV: missing column(s) {', '.join(missing)} "
            f"(header has: {', '.join(header)})",
            line=header_line,
        )
    col = {name: i for i, name in reversed(list(enumerate(header)))}
    missions: list[tuple[MissionRequest, int]] = []
    bad: list[MissionFileError] = []
    filtered: list[FilteredRow] = []
    try:
        for row in reader:
            line = reader.line_num
            if not any(cell.strip() for cell in row):
                continue  # blank line
            if len(row) != len(header):
                bad.append(
                    MissionFileError(
                        path,
                        f"expected {len(header)} fields as in the header, got {len(row)}",
                        line=line,
                    )
                )
                continue
            cells = {name: row[i].strip() for name, i in col.items()}
            result = _row(cells, path, line, template, params or {})
            if isinstance(result, MissionFileError):
                bad.append(result)
            elif not result[1].meets(min_confidence):
                filtered.append(
                    FilteredRow(f"{path}:{line}", f"confidence {result[1]} below {min_confidence}")
                )
            else:
                missions.append((result[0], line))
    except csv.Error as exc:
        bad.append(MissionFileError(path, f"unreadable CSV: {exc}", line=reader.line_num))
    return missions, bad, filtered


def _number(cells: Mapping[str, str], name: str) -> float | str:
    text = cells[name]
    try:
        v = float(text)
    except ValueError:
        return f"{name}: expected a number, got {text!r}"
    return v if math.isfinite(v) else f"{name}: expected a finite number, got {text!r}"


def _row(
    cells: Mapping[str, str],
    path: str,
    line: int,
    template: str,
    params: Mapping[str, float],
) -> tuple[MissionRequest, Confidence] | MissionFileError:
    def error(message: str) -> MissionFileError:
        return MissionFileError(path, message, line=line)

    lat, lon = _number(cells, "latitude"), _number(cells, "longitude")
    for v in (lat, lon):
        if isinstance(v, str):
            return error(v)
    assert isinstance(lat, float) and isinstance(lon, float)
    if not -90.0 <= lat <= 90.0:
        return error(f"latitude: expected -90..90 degrees, got {cells['latitude']!r}")
    if not -180.0 <= lon <= 180.0:
        return error(f"longitude: expected -180..180 degrees, got {cells['longitude']!r}")
    date = cells["acq_date"]
    try:
        ok = _DATE.match(date) is not None and bool(dt.date.fromisoformat(date))
    except ValueError:
        ok = False
    if not ok:
        return error(f"acq_date: expected a date YYYY-MM-DD, got {date!r}")
    hhmm = cells["acq_time"]
    if not _TIME.match(hhmm) or int(hhmm) // 100 > 23 or int(hhmm) % 100 > 59:
        return error(f"acq_time: expected a UTC time HHMM (e.g. 0942), got {hhmm!r}")
    confidence = _parse_confidence(cells["confidence"])
    if confidence is None:
        return error(
            "confidence: expected a percentage 0-100 (MODIS) or l, n, h (VIIRS), "
            f"got {cells['confidence']!r}"
        )
    frp = ""
    if cells.get("frp"):
        v = _number(cells, "frp")
        if isinstance(v, str) or v < 0:
            return error(f"frp: expected a fire radiative power >= 0 (MW), got {cells['frp']!r}")
        frp = f" frp {v:g} MW"
    sensor = " ".join(cells[c] for c in ("instrument", "satellite") if cells.get(c))
    t = int(hhmm)
    name = (
        f"FIRMS {sensor + ' ' if sensor else ''}{date} {t // 100:02d}:{t % 100:02d}Z "
        f"{lat:.5f},{lon:.5f} conf {confidence}{frp}"
    )
    return (
        MissionRequest(
            template=template,
            at=GeoPoint(lat, lon),
            params=params,
            name=name,
            source=f"{path}:{line}",
        ),
        confidence,
    )
