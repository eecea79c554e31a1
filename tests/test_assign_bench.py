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
    exact.brute_force_checked, exact.matches_brute_force = 3, True
    over = _Row("exact", 100, 6, "101x36", "window", None, None, None, over_budget=2, instances=3)
    greedy = _Row(
        "greedy", 10, 3, "21x8", "exact", 0.0002, 30.0, False,
        violates=2 / 3, cost_ratio=1.25, nominal_ratio=0.8, instances=3,
    )  # fmt: skip
    fine = _Row("exact", 1000, 6, "101x36", "exact", 0.5, 30.0, True, instances=8)
    fine.max_seconds = 1.2
    return [exact, over, greedy, fine]


def test_summary_reports_targets_brute_force_ratio_and_greedy() -> None:
    lines = _summary(_rows(), quick=False)
    assert "target paper case (21x8, exact offsets): 4.0 ms (target < 5 ms): met" in lines
    assert any("k = 6, V = 100" in x and "window" in x and "NOT met" in x for x in lines)
    assert any("up to V = 10" in x and "120x faster" in x for x in lines)
    assert any("2/3 (67%) break a constraint" in x and "mean 1.250" in x for x in lines)
    assert any("mean 0.800" in x for x in lines)
    # The fine-grid target is on every instance: one row over budget and one
    # whose slowest seed takes 1.2 s both fail it; the worst is named.
    assert (
        "target k <= 6 on 101x36 below 1 s on every instance at every V: NOT met (2 rows);"
        " slowest: k = 6, V = 100, window offsets, over budget"
    ) in lines
    assert "exact rows over budget: 1 of 3" in lines
    assert "exact equal to brute force on all 3 instances brute force finished" in lines


def test_rows_serialise_non_finite_costs_as_null() -> None:
    row = _Row("exact", 3, 6, "21x8", "exact", 0.002, math.inf, True, instances=3)
    out = json.loads(json.dumps(row.as_json()))
    assert out["cost"] is None
    assert out["optimal"] is True
    assert out["over_budget"] == 0
    assert out["max_seconds"] is None and out["nodes"] is None
    assert out["brute_force_checked"] == 0 and out["matches_brute_force"] is None


def test_bad_out_directory_is_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    assert main(["bench", "assign", "--out", str(blocker / "sub")]) == 2
    assert "--out" in capsys.readouterr().err


def test_cpu_time_is_reported_beside_wall_time() -> None:
    """On a shared machine wall time waits for a core: the targets are also read on CPU time."""
    rows = _rows()
    rows[0].cpu_seconds = 0.003  # paper case: 4.0 ms wall, 3.0 ms CPU
    rows[3].cpu_seconds, rows[3].max_cpu_seconds = 0.4, 0.9
    lines = _summary(rows, quick=False)
    assert "target paper case (21x8, exact offsets): 4.0 ms (target < 5 ms): met" in lines
    assert "target paper case (21x8, exact offsets), CPU time: 3.0 ms (target < 5 ms): met" in lines
    # The row over budget has no CPU time either, so the fine-grid target fails on it.
    assert (
        "target k <= 6 on 101x36 below 1 s on every instance at every V, CPU time: NOT met"
        " (1 rows); slowest: k = 6, V = 100, window offsets, over budget"
    ) in lines
    out = json.loads(json.dumps(rows[3].as_json()))
    assert out["cpu_seconds"] == 0.4 and out["max_cpu_seconds"] == 0.9
    rows.pop(1)
    lines = _summary(rows, quick=False)
    assert (
        "target k <= 6 on 101x36 below 1 s on every instance at every V, CPU time: met;"
        " slowest: k = 6, V = 1000, exact offsets, 0.900 s"
    ) in lines


def test_against_another_checkout_times_both_and_compares_plans(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--against DIR`` runs both versions side by side; against itself every plan is the same."""
    import collabtask.bench.assign as bench

    monkeypatch.setattr(
        bench, "_shapes", lambda quick: [(3, "21x8", "exact", 10), (6, "21x8", "window", 3)]
    )
    root = Path(bench.__file__).resolve().parents[3]
    assert main(["bench", "assign", "--quick", "--json", "--against", str(root)]) == 0
    captured = capsys.readouterr()
    rows = json.loads(captured.out)
    assert [(r["tasks"], r["vehicles"]) for r in rows] == [(3, 10), (6, 3)]
    for r in rows:
        assert r["instances"] == 2 and r["same_plan"] == 2 and r["identical"] == 2
        assert r["nodes"] == r["base_nodes"] and r["max_nodes"] == r["base_max_nodes"]
        assert r["cpu_seconds"] > 0 and r["base_cpu_seconds"] > 0 and r["cpu_ratio"] > 0
        assert r["max_seconds"] >= r["seconds"]
    assert "4 of 4 instances the same plan (4 with the same search nodes too)" in captured.err


def test_against_a_directory_without_the_code_is_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["bench", "assign", "--against", str(tmp_path)]) == 2
    assert "no src/collabtask/assign" in capsys.readouterr().err
