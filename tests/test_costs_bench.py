"""``collabtask bench costs`` runs and reports every measurement (smoke run)."""

from __future__ import annotations

import json

import pytest

from collabtask.cli import main


def test_bench_costs_json_reports_compute_and_encoding(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "costs", "--json", "--draws", "3"]) == 0
    result = json.loads(capsys.readouterr().out)
    kinds = {r["kind"] for r in result["compute"]}
    assert {"ucav", "fixed-wing", "rotorcraft", "ground"} <= kinds
    assert {r["grid"] for r in result["compute"]} == {"paper 21x8", "fine 101x72"}
    for r in result["encoding"]:
        assert r["max_rel_error"] <= r["bound_rel_error"]
        assert 0 < r["median_ratio"] < 1


def test_bench_costs_table_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "costs", "--draws", "1"]) == 0
    out = capsys.readouterr().out
    assert "grid16" in out and "pwl16" in out


def test_bench_costs_rejects_bad_draws(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["bench", "costs", "--draws", "0"])
    assert "--draws" in capsys.readouterr().err
