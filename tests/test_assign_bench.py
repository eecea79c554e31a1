"""``collabtask bench assign``: its rows, summary lines and bad input (no sweep is run)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from collabtask.bench.assign import _Row, _summary
from collabtask.cli import main


def _rows() -> list[_Row]:
    exact = _Row("exact", 10, 3, "21x8", "exact", 0.004, 40.0, True, instances=3)
    exact.speedup_vs_brute_force = 120.0
    over = _Row("exact", 100, 6, "101x36", "window", None, None, None, over_budget=2, instances=3)
    greedy = _Row(
        "greedy", 10, 3, "21x8", "exact", 0.0002, 30.0, False,
        violates=2 / 3, cost_ratio=1.25, nominal_ratio=0.8, instances=3,
    )  # fmt: skip
    return [exact, over, greedy]


def test_summary_reports_targets_brute_force_ratio_and_greedy() -> None:
    lines = _summary(_rows(), quick=False)
    assert "target paper case (21x8, exact offsets): 4.0 ms (target < 10 ms): met" in lines
    assert any("k = 6, V = 100" in x and "window" in x and "NOT met" in x for x in lines)
    assert any("up to V = 10" in x and "120x faster" in x for x in lines)
    assert any("2/3 (67%) break a constraint" in x and "mean 1.250" in x for x in lines)
    assert any("mean 0.800" in x for x in lines)


def test_rows_serialise_non_finite_costs_as_null() -> None:
    row = _Row("exact", 3, 6, "21x8", "exact", 0.002, math.inf, True, instances=3)
    out = json.loads(json.dumps(row.as_json()))
    assert out["cost"] is None
    assert out["optimal"] is True
    assert out["over_budget"] == 0


def test_bad_out_directory_is_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    assert main(["bench", "assign", "--out", str(blocker / "sub")]) == 2
    assert "--out" in capsys.readouterr().err
