"""``collabtask bench sim`` reports the real-time factor and the claims per task of each team."""

from __future__ import annotations

import json

import pytest

from collabtask.cli import main


def test_bench_sim_json_reports_speed_and_loss_free_claims(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["bench", "sim", "--json", "--quick", "--teams", "10,4"]) == 0
    rows = json.loads(capsys.readouterr().out)["teams"]
    assert [r["vehicles"] for r in rows] == [10, 4]
    ten, four = rows
    assert ten["target_speedup"] == 1000.0 and four["target_speedup"] is None
    for r in rows:
        assert r["speedup"] > 0 and r["cpu_speedup"] > 0 and r["cpu_time"] > 0
        assert r["meets_speedup"] in (None, r["speedup"] >= 1000.0)
        free = r["loss_free"]
        assert free["tasks"] == r["tasks"]["injected"] > 0
        # Claim 3's handshake on a loss-free radio: one offer, about one claim, one ack each.
        assert free["offers_per_task"] == 1.0
        assert 1.0 <= free["claims_per_task"] <= 2.0 and free["meets_claims"] is True
        assert free["lead_acks_per_task"] <= free["claims_per_task"]


def test_bench_sim_table_names_the_targets(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "sim", "--quick", "--teams", "10"]) == 0
    out = capsys.readouterr().out
    assert "1,000x" in out and "loss-free" in out
