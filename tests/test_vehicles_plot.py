"""``collabtask plot costs``: the paper's Figures 4-6 as PNG files."""

from __future__ import annotations

from pathlib import Path

import pytest

from collabtask.cli import main

PNG = b"\x89PNG\r\n\x1a\n"


def test_plot_costs_writes_the_paper_figures(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["plot", "costs", "--out", str(tmp_path)]) == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == [
        "costs_min_vs_heading.png",
        "costs_surface_doug2.png",
        "costs_surface_doug3.png",
        "costs_surface_doug4.png",
        "costs_vs_time.png",
    ]
    for p in tmp_path.iterdir():
        assert p.read_bytes()[:8] == PNG
    assert "costs_vs_time.png" in capsys.readouterr().out


def test_plot_costs_from_a_scenario_file(tmp_path: Path) -> None:
    scenario = tmp_path / "s.toml"
    scenario.write_text(
        '[[vehicle]]\nid = "heli"\nkind = "rotorcraft"\nat = [0, 0, 90]\n'
        '[[vehicle]]\nid = "truck"\nkind = "ground"\nat = [100, -50, 0]\nspeed = 3.0\n'
    )
    out = tmp_path / "out"
    code = main(
        [
            "plot",
            "costs",
            "--scenario",
            str(scenario),
            "--vehicle",
            "heli",
            "--task",
            "assess",
            "--target",
            "400,300",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    assert (out / "costs_surface_heli.png").exists()
    assert not (out / "costs_surface_truck.png").exists()


@pytest.mark.parametrize(
    ("toml", "extra", "message"),
    [
        ('[[vehicle]]\nid = "a"\nat = [0, 0]\n', [], "vehicle[0].at"),
        ('[[vehicle]]\nid = "a"\nkind = "blimp"\nat = [0, 0, 0]\n', [], "unknown vehicle kind"),
        ("[[vehicle]\n", [], "invalid TOML"),
        ("title = 'x'\n", [], "no [[vehicle]] tables"),
        ('[[vehicle]]\nid = "a"\nat = [0, 0, 0]\n', ["--target", "1;2"], "--target"),
        ('[[vehicle]]\nid = "a"\nat = [0, 0, 0]\n', ["--task", "juggle"], "--task"),
        ('[[vehicle]]\nid = "a"\nat = [0, 0, 0]\n', ["--vehicle", "b"], "--vehicle"),
        ('[[vehicle]]\nid = "a"\nat = [0, 0, 0]\n', ["--h-step", "7"], "--h-step"),
    ],
)
def test_plot_costs_bad_input_is_one_clear_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], toml: str, extra: list[str], message: str
) -> None:
    scenario = tmp_path / "s.toml"
    scenario.write_text(toml)
    code = main(
        ["plot", "costs", "--scenario", str(scenario), "--out", str(tmp_path / "o"), *extra]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert "Traceback" not in err
