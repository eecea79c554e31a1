"""What every command shares: --version, defaults in --help, one-line errors, quiet pipes."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

from collabtask import cli

EXAMPLES = Path(__file__).parent.parent / "examples"


def test_version_names_the_installed_package(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stop:
        cli.main(["--version"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("collabtask ") and out.split()[1][0].isdigit()


def test_every_help_shows_the_defaults_its_text_does_not() -> None:
    parser = cli.build_parser()
    checked = 0
    for sub in _subparsers(parser):
        text = sub.format_help()
        for action in sub._actions:
            if (
                action.option_strings
                and action.default not in (None, False, argparse.SUPPRESS, [], ())
                and action.help
            ):
                checked += 1
                assert "default" in text.lower(), (sub.prog, action.dest)
                words = f"(default: {action.default})"
                assert "default" in (action.help or "").lower() or words in " ".join(
                    text.split()
                ), (sub.prog, action.dest, action.default)
    assert checked > 20


def _subparsers(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for p in action.choices.values():
                out.append(p)
                out.extend(_subparsers(p))
    return out


def test_an_unexpected_error_is_one_line_unless_debug(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def broken(args: argparse.Namespace) -> int:
        raise ZeroDivisionError("a bug of ours")

    from collabtask.sim import cli as sim_cli

    monkeypatch.setattr(sim_cli, "run", broken)
    code = cli.main(["sim", str(EXAMPLES / "demo.toml")])
    err = capsys.readouterr().err
    assert code == 1
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("collabtask sim: error: ZeroDivisionError: a bug of ours")
    with pytest.raises(ZeroDivisionError):
        cli.main(["--debug", "sim", str(EXAMPLES / "demo.toml")])


@pytest.mark.parametrize(
    "argv",
    [["demo", "--json"], ["sim", str(EXAMPLES / "lossy-ten.toml"), "--events"]],
    ids=["json", "tables"],
)
def test_output_into_a_closed_pipe_ends_quietly(argv: list[str]) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "collabtask", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # what `| head` does once it has read enough; here before any output
    err = proc.stderr.read().decode()
    proc.stderr.close()
    # 141 as a shell reports SIGPIPE (ours), 1 from rich's own broken-pipe exit (tables).
    assert proc.wait(timeout=120) in (1, 141)
    assert "Traceback" not in err and "BrokenPipeError" not in err, err


@pytest.mark.parametrize(
    "argv",
    [
        ["soak", "--seeds", "x"],
        ["bench", "nope"],
        ["keys", "gen"],
        ["node", "--id", "v1", "--at=0,0,0", "--insecure", "--port", "70000"],
        ["console", "--port", "-1"],
    ],
)
def test_a_usage_mistake_is_one_line_naming_it(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as stop:
        cli.main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "usage:" not in err, err
    assert err.startswith("collabtask ") and ": error: " in err


def test_every_port_option_says_the_same_thing() -> None:
    said = set()
    for argv in (
        ["node", "--id", "v1", "--at=0,0,0", "--insecure", "--port", "70000"],
        ["inject", "three-phase", "--at=0,0", "--insecure", "--port", "70000"],
        ["console", "--transport", "udp", "--insecure", "--udp-port", "70000"],
    ):
        done = subprocess.run(
            [sys.executable, "-m", "collabtask", *argv], capture_output=True, text=True, timeout=60
        )
        assert done.returncode == 2, done.stderr
        said.add(done.stderr.split(": error: ", 1)[1].replace("--udp-port", "--port"))
    assert said == {
        "argument --port: expected a port number in 1..65535, got '70000' (--help lists the options)\n"
    }


def test_a_console_whose_port_is_taken_says_so_in_one_line_before_serving() -> None:
    import socket

    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        done = subprocess.run(
            [
                sys.executable,
                "-m",
                "collabtask",
                "console",
                "--scenario",
                str(EXAMPLES / "three-phase.toml"),
                "--port",
                str(port),
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert done.returncode == 1
    assert done.stderr.startswith(f"collabtask console: error: cannot listen on 127.0.0.1:{port}: ")
    assert done.stderr.count("\n") == 1 and " on http://" not in done.stderr, done.stderr


def test_a_key_of_another_id_names_the_id_it_is_for(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    keys = tmp_path / "keys"
    assert cli.main(["keys", "gen", "--id", "op", "--out", str(keys)]) == 0
    roster = tmp_path / "roster.toml"
    assert (
        cli.main(["keys", "roster", "--team", "t", str(keys / "op.pub"), "--out", str(roster)]) == 0
    )
    capsys.readouterr()
    argv = ["node", "--id", "bob", "--at=0,0,0", "--identity", str(keys / "op.key")]
    assert cli.main([*argv, "--roster", str(roster)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"{keys / 'op.key'} is the key of 'op', not of 'bob' (pass --id op," in err


def test_a_table_into_a_pipe_keeps_whole_cells() -> None:
    # Issue 16: rich assumed 80 columns when piped and cut cells short ("0.182/0…").
    done = subprocess.run(
        [sys.executable, "-m", "collabtask", "bench", "costs", "--draws", "4"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "…" not in done.stdout
    assert "enc/dec µs" in done.stdout and "pwl16 B med/max" in done.stdout


def _commands() -> list[list[str]]:
    """Every runnable command path: ["demo"], ["bench", "sim"], ["keys", "gen"], ..."""

    def walk(parser: argparse.ArgumentParser, path: list[str]) -> list[list[str]]:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            return [path]
        return [p for name, sub in subs[0].choices.items() for p in walk(sub, [*path, name])]

    return walk(cli.build_parser(), [])


def test_the_smoke_covers_every_command() -> None:
    paths = {" ".join(p) for p in _commands()}
    assert {"demo", "sim", "soak", "node", "inject", "team", "console", "bench sim"} <= paths
    assert len(paths) >= 15


@pytest.mark.parametrize("path", _commands(), ids=" ".join)
def test_smoke_every_command_helps_and_refuses_a_bad_option_in_one_line(
    path: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as stop:
        cli.main([*path, "--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: collabtask {' '.join(path)}"), out[:200]
    with pytest.raises(SystemExit) as stop:
        cli.main([*path, "--no-such-option"])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    # The unknown option, or first what the command cannot do without.
    assert err.startswith(f"collabtask {' '.join(path)}: error: "), err
    assert "--no-such-option" in err or "required" in err, err


def test_a_negative_position_is_a_value_not_an_option() -> None:
    # Issue 16: `--at -100,0` said "expected one argument"; only `--at=-100,0` worked.
    parser = cli.build_parser()
    args = parser.parse_args(["inject", "three-phase", "--at", "-100,0", "--insecure"])
    assert args.at == "-100,0"
    args = parser.parse_args(["node", "--id", "v1", "--at", "-1.5e3,-20,90", "--insecure"])
    assert args.at == "-1.5e3,-20,90"


def test_a_revoked_key_file_that_does_not_exist_is_named_as_missing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    keys = tmp_path / "keys"
    assert cli.main(["keys", "gen", "--id", "op", "--out", str(keys)]) == 0
    missing = str(keys / "gone.pub")
    argv = ["keys", "roster", "--team", "t", "--revoke", missing, "--out", str(tmp_path / "r.toml")]
    assert cli.main([*argv, str(keys / "op.pub")]) == 2
    assert capsys.readouterr().err.endswith(f"--revoke {missing!r}: no such key file\n")
