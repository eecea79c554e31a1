"""The vehicle-kind catalogue: kinds read from TOML and checked against the estimators.

Above both :mod:`._kinds` (the data) and :mod:`._estimators` (the
strategies a kind names), so neither imports the other's module back.
"""

from __future__ import annotations

from functools import cache
from importlib import resources
from pathlib import Path

import msgspec

from collabtask._compat import tomllib

from ._estimators import ESTIMATORS
from ._kinds import VehicleKind, VehicleKindError

__all__ = ["load_vehicle_kinds", "vehicle_kind"]

_DEFAULT = "vehicles.toml"


def _read(path: Path | None) -> tuple[str, dict[str, object]]:
    if path is None:
        src = resources.files("collabtask").joinpath("data").joinpath(_DEFAULT)
        where = f"collabtask/data/{_DEFAULT}"
        text = src.read_text(encoding="utf-8")
    else:
        where = str(path)
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as exc:
            raise VehicleKindError(f"{where}: cannot read: {exc.strerror}") from None
    try:
        return where, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise VehicleKindError(f"{where}: invalid TOML: {exc}") from None


def load_vehicle_kinds(path: Path | str | None = None) -> dict[str, VehicleKind]:
    """Load vehicle kinds from a TOML file (default: the packaged ``vehicles.toml``).

    Raises :class:`VehicleKindError` naming the file and the offending field.
    """
    where, doc = _read(Path(path) if path is not None else None)
    tables = doc.get("kind")
    if not isinstance(tables, list) or not tables:
        raise VehicleKindError(f"{where}: expected one or more [[kind]] tables")
    kinds: dict[str, VehicleKind] = {}
    for i, table in enumerate(tables):
        try:
            kind = msgspec.convert(table, VehicleKind, strict=False)
        except (msgspec.ValidationError, ValueError) as exc:
            raise VehicleKindError(f"{where}: kind[{i}]: {exc}") from None
        if kind.estimator not in ESTIMATORS:
            raise VehicleKindError(
                f"{where}: kind[{i}] ({kind.name}): unknown estimator {kind.estimator!r};"
                f" known: {sorted(ESTIMATORS)}"
            )
        if kind.name in kinds:
            raise VehicleKindError(f"{where}: kind[{i}]: duplicate name {kind.name!r}")
        kinds[kind.name] = kind
    return kinds


@cache
def _packaged() -> dict[str, VehicleKind]:
    return load_vehicle_kinds()


def vehicle_kind(name: str) -> VehicleKind:
    """The packaged vehicle kind called ``name`` (``KeyError`` lists the known ones)."""
    kinds = _packaged()
    try:
        return kinds[name]
    except KeyError:
        raise KeyError(f"unknown vehicle kind {name!r}; known: {sorted(kinds)}") from None
