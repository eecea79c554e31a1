"""The commands of README.md and docs/*.md, found and run as a reader would run them.

tests/test_docs.py is the test; this module finds the command lines of the docs'
code blocks, decides how each is checked, and runs them.  A command line is a line of
a fenced or indented code block that starts (after an optional ``$ ``) with
``collabtask ``, ``python3 -m collabtask``, ``python3 fuzz/``, ``sh scripts/``,
``bash scripts/`` or an assignment such as ``EPOCH=...``; a line such as
``collabtask inject: error: ...`` is a message, not a command.  Each is one of:

- a **synopsis** (placeholders such as ``FILE``, ``N``, ``LAT,LON``, ``[--json]``,
  ``[auth]`` or ``...``): not run; its subcommand must exist and every ``--option``
  it names must be an option of that subcommand;
- **parsed**, in a block marked ``<!-- not run: WHY -->`` on the nearest non-blank
  line before it: the real argument parser must accept it (``$EPOCH`` and
  ``$(date +%s)`` substituted), and a script it names must exist;
- part of a **session**, a block with a command sent to the background (``... &``):
  the whole block runs as one bash script; every foreground line must exit 0 and
  every server (started with ``&``, or ``console``/``router``/``team``/``node`` in
  the foreground, which the script sends to the background) must still be up a few
  seconds after the last line;
- **run** as written, otherwise: a server must stay up a few seconds, anything else
  must exit 0 -- unless the block is a transcript (``$ cmd`` then its output) whose
  output shows an ``error:`` line: then it must exit non-zero and print that line
  (up to any ``...`` in it).

Nothing may print a traceback (or the CLI's "an unexpected error" line).  Every
command runs in its own process group, marked by an environment variable; when it
is done the group is terminated, then killed, and any process still carrying the
mark is killed and reported.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))

MARKER = re.compile(r"^\s*<!--\s*not run:\s*(?P<why>\S.*?)\s*-->\s*$")
COMMAND = re.compile(
    r"^(collabtask\s|python3 -m collabtask\b|python3 fuzz/|sh scripts/|bash scripts/"
    r"|[A-Z_][A-Z0-9_]*=)"
)
MESSAGE = re.compile(r"^collabtask(\s+[\w-]+)*:\s")  # "collabtask inject: error: ..."
NOT_SHELL = {"python", "toml", "json", "mermaid", "javascript", "js", "html", "css", "yaml"}
SERVERS = {"console", "router", "team", "node"}
TRACEBACK = ("Traceback (most recent call last)", "(an unexpected error")
SETTLE = 3.0  # seconds a server must stay up
MARK = "COLLABTASK_DOCTEST"  # environment variable every process of a command carries


@dataclass
class Block:
    path: Path
    line: int  # 1-based line of the block's first content line
    lines: list[tuple[int, str]]  # (line number, logical line) after continuations
    marker: str | None  # the reason of a "not run" marker
    session: bool = False
    transcript: bool = False


@dataclass
class Command:
    block: Block
    line: int
    text: str  # the logical line, "$ " removed
    kind: str  # "synopsis" | "parse" | "session" | "run"
    expect: list[str] = field(default_factory=list)  # error lines its output must show

    @property
    def id(self) -> str:
        path = self.block.path
        return f"{path.relative_to(ROOT) if ROOT in path.parents else path.name}:{self.line}"


# -- finding blocks and commands ------------------------------------------------------


def _logical(raw: list[tuple[int, str]]) -> list[tuple[int, str]]:
    """Join backslash continuations; keep the first line's number."""
    out: list[tuple[int, str]] = []
    pending: tuple[int, str] | None = None
    for n, text in raw:
        if pending is not None:
            text = pending[1] + "\n" + text
            n = pending[0]
            pending = None
        elif out and text[:1].isspace() and text.lstrip().startswith("["):
            # a synopsis wrapped onto an indented line of [--options]
            first, previous = out.pop()
            n, text = first, previous + "\n" + text
        if text.rstrip().endswith("\\"):
            pending = (n, text)
        else:
            out.append((n, text))
    if pending is not None:
        out.append(pending)
    return out


def _marker_before(lines: list[str], index: int) -> str | None:
    """The reason of a "not run" marker on the nearest non-blank line before ``index``."""
    k = index - 1
    while k >= 0 and not lines[k].strip():
        k -= 1
    if k >= 0 and (m := MARKER.match(lines[k])):
        return m.group("why")
    return None


def blocks(path: Path) -> list[Block]:
    """The shell code blocks of one Markdown file: fenced ones and indented ones."""
    lines = path.read_text(encoding="utf-8").split("\n")
    found: list[Block] = []
    i = 0
    in_list = False
    while i < len(lines):
        text = lines[i]
        fence = re.match(r"^(\s*)(```+|~~~+)\s*([\w-]*)", text)
        if fence:
            indent, ticks, lang = fence.groups()
            j = i + 1
            while j < len(lines) and not lines[j].strip().startswith(ticks):
                j += 1
            if lang.lower() not in NOT_SHELL:
                raw = [(k + 1, lines[k][len(indent) :]) for k in range(i + 1, j)]
                found.append(Block(path, i + 2, _logical(raw), _marker_before(lines, i)))
            i = j + 1
            continue
        if re.match(r"^\s*([-*+]|\d+\.)\s", text):
            in_list = True
        elif not text.strip():
            pass
        elif not text.startswith(" "):
            in_list = False
        previous_blank = i == 0 or not lines[i - 1].strip() or MARKER.match(lines[i - 1])
        if text.startswith("    ") and text.strip() and previous_blank and not in_list:
            j = i
            raw = []
            while j < len(lines) and (lines[j].startswith("    ") or not lines[j].strip()):
                raw.append((j + 1, lines[j][4:]))
                j += 1
            while raw and not raw[-1][1].strip():
                raw.pop()
            found.append(Block(path, i + 1, _logical(raw), _marker_before(lines, i)))
            i = j
            continue
        i += 1
    for b in found:
        b.transcript = any(t.startswith("$ ") for _, t in b.lines)
        b.session = not b.transcript and any(
            _statements(t) and _statements(t)[-1][1] == "&" for _, t in b.lines
        )
    return found


def commands(path: Path) -> list[Command]:
    out: list[Command] = []
    for b in blocks(path):
        for k, (n, text) in enumerate(b.lines):
            if b.transcript:
                if not text.startswith("$ "):
                    continue
                text = text[2:]
            text = text.strip()
            if not COMMAND.match(text) or MESSAGE.match(text):
                continue
            if is_synopsis(text):
                kind = "synopsis"
            elif b.marker is not None:
                kind = "parse"
            elif b.session:
                kind = "session"
            else:
                kind = "run"
            cmd = Command(b, n, text, kind)
            if b.transcript:
                for _, output in b.lines[k + 1 :]:
                    if output.startswith("$ "):
                        break
                    if "error:" in output:
                        cmd.expect.append(output.strip().split("...")[0].rstrip())
            out.append(cmd)
    return out


def all_commands() -> list[Command]:
    return [c for p in DOCS for c in commands(p)]


# -- shell text -------------------------------------------------------------------------


def strip_comment(text: str) -> str:
    """``text`` without a trailing shell comment (a ``#`` after a blank, outside quotes)."""
    quote = ""
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = ""
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or text[i - 1].isspace()):
            return text[:i].rstrip()
    return text.rstrip()


def substitute(text: str, env: dict[str, str]) -> str:
    """``$(date +%s)``, ``$VAR`` and ``${VAR}`` replaced as a shell would."""
    text = text.replace("$(date +%s)", str(int(time.time())))
    return re.sub(r"\$\{?([A-Za-z_][A-Za-z0-9_]*)\}?", lambda m: env.get(m.group(1), ""), text)


def _statements(text: str) -> list[tuple[list[str], str]]:
    """Shell statements of a line as (words, the separator that ends them)."""
    lex = shlex.shlex(strip_comment(text).replace("\\\n", " "), posix=True, punctuation_chars=";&|")
    lex.whitespace_split = True
    lex.commenters = ""
    words: list[str] = []
    out: list[tuple[list[str], str]] = []
    try:
        tokens = list(lex)
    except ValueError:  # an unbalanced quote: one statement, as best we can
        return [(text.split(), "")]
    for token in tokens:
        if token and set(token) <= set(";&|"):
            out.append((words, token))
            words = []
        else:
            words.append(token)
    if words:
        out.append((words, ""))
    return out


PLACEHOLDER = re.compile(r"(?<![\w$])[A-Z][A-Z0-9_]*(?!\w)")


def is_synopsis(text: str) -> bool:
    """Whether a command line shows placeholders rather than values."""
    for words, _ in _statements(substitute(text, {"EPOCH": "0"})):
        for w in words:
            if "..." in w or w.startswith("[") or w.endswith("]"):
                return True
            if "=" in w and not w.startswith("-"):
                continue  # VAR=value
            if PLACEHOLDER.search(w):
                return True
    return False


def program(words: list[str]) -> list[str] | None:
    """The arguments after ``collabtask`` / ``python3 -m collabtask``, or None."""
    if words[:1] == ["collabtask"]:
        return words[1:]
    if words[:3] == ["python3", "-m", "collabtask"]:
        return words[3:]
    return None


def subcommand(args: list[str]) -> list[str]:
    """The subcommand path (``["bench", "sim"]``) an argument list names."""
    parser = _parser()
    path: list[str] = []
    for word in args:
        if word.startswith("-"):
            continue
        choices = _subparsers(parser)
        if choices is None or word not in choices:
            break
        path.append(word)
        parser = choices[word]
    return path


@functools.cache
def _parser() -> argparse.ArgumentParser:
    from collabtask.cli import build_parser

    return build_parser()


def _subparsers(parser: object) -> dict[str, object] | None:
    assert isinstance(parser, argparse.ArgumentParser)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return None


def check_synopsis(text: str) -> list[str]:
    """What is wrong with a synopsis line: an unknown subcommand or option."""
    problems: list[str] = []
    for words, _ in _statements(text):
        args = program(words)
        if args is None:
            problems += check_script(words, parse=False)
            continue
        parser = _parser()
        path: list[str] = []
        options = [w.strip("[]") for w in args]
        for word in options:
            choices = _subparsers(parser)
            if word.startswith("-") or choices is None:
                continue
            if word not in choices:
                break
            path.append(word)
            sub = choices[word]
            assert isinstance(sub, argparse.ArgumentParser)
            parser = sub
        if _subparsers(parser) is not None:
            problems.append(f"{' '.join(['collabtask', *path])}: no such command in {args}")
            continue
        known = set(parser._option_string_actions)
        for word in options:
            if word.startswith("--"):
                name = word.split("=", 1)[0]
                if name not in known:
                    problems.append(f"collabtask {' '.join(path)}: no option {name}")
    return problems


def check_script(words: list[str], parse: bool) -> list[str]:
    """A script a command names must exist; for ``python3 SCRIPT``, its options too."""
    if words and re.fullmatch(r"[A-Z_][A-Z0-9_]*=.*", words[0]):
        words = words[1:]
    if not words or words[0] == "sleep":
        return []
    if words[0] in ("sh", "bash", "python3") and len(words) > 1:
        script = ROOT / words[1]
        if not script.is_file():
            return [f"{words[1]}: no such file"]
        if words[0] == "python3":
            help_text = subprocess.run(
                [sys.executable, str(script), "--help"],
                capture_output=True,
                text=True,
                timeout=60,
                env=environment(),
            ).stdout
            return [
                f"{words[1]}: no option {w.split('=')[0]}"
                for w in words[2:]
                if w.strip("[]").startswith("--") and w.strip("[]").split("=")[0] not in help_text
            ]
        return []
    if parse:
        return [f"{words[0]}: not a command this test knows how to check"]
    return []


def check_parse(text: str, env: dict[str, str]) -> list[str]:
    """The real argument parser's complaints about a line not run (none if it parses)."""
    import io

    env = dict(env)
    problems: list[str] = []
    for words, _ in _statements(substitute(text, env)):
        while words and (m := re.fullmatch(r"([A-Za-z_][A-Za-z0-9_]*)=(.*)", words[0])):
            env[m.group(1)] = m.group(2)
            words = words[1:]
        args = program(words)
        if args is None:
            problems += check_script(words, parse=True)
            continue
        err = io.StringIO()
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                _parser().parse_args(args)
        except SystemExit as exc:
            if exc.code not in (0, None):
                problems.append(err.getvalue().strip() or f"exit {exc.code}")
    return problems


def assignments(cmds: list[Command], before: int) -> list[str]:
    """The ``VAR=...`` statements of a page's command lines before line ``before``."""
    out: list[str] = []
    for c in cmds:
        if c.line >= before:
            break
        first = strip_comment(c.text).split(";")[0].strip()
        # VAR=value or VAR=$(command with spaces), alone before any ';'
        if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*=(\$\([^)]*\)|\S*)", first):
            out.append(first)
    return out


# -- running ----------------------------------------------------------------------------


def environment(mark: str = "") -> dict[str, str]:
    """This interpreter's bin directory first on PATH, and this tree's code importable."""
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([*_bin_dirs(), env.get("PATH", "")])
    src = str(ROOT / "src")
    env["PYTHONPATH"] = os.pathsep.join([src, *filter(None, [env.get("PYTHONPATH")])])
    env["PYTHONUNBUFFERED"] = "1"
    env.pop("COLUMNS", None)
    if mark:
        env[MARK] = mark
    return env


def _bin_dirs() -> list[str]:
    """This interpreter's bin directory, and a ``collabtask`` of this interpreter's if
    that directory has none (the package not installed, only importable)."""
    bindir = os.path.dirname(sys.executable)
    if shutil.which("collabtask", path=bindir):
        return [bindir]
    shim = Path(tempfile.gettempdir()) / f"collabtask-doctest-bin-{os.getuid()}"
    shim.mkdir(exist_ok=True)
    script = shim / "collabtask"
    text = f"#!{sys.executable}\nimport sys\nfrom collabtask.cli import main\nsys.exit(main())\n"
    if not script.exists() or script.read_text() != text:
        script.write_text(text)
        script.chmod(0o755)
    return [bindir, str(shim)]


def scratch(directory: Path) -> Path:
    """A working directory holding copies of the repository's examples/ (and tests/data/)."""
    directory.mkdir(parents=True, exist_ok=True)
    for name in ("examples",):
        if not (directory / name).exists():
            shutil.copytree(ROOT / name, directory / name)
    return directory


def provide(text: str, directory: Path) -> None:
    """Copy into ``directory`` the repository files a command names (``fuzz/run.py``)."""
    for words, _ in _statements(text):
        for word in words:
            path = word.split("=", 1)[-1]
            if path.split("/", 1)[0] not in ("docs", "src", "tests", "scripts", "fuzz"):
                continue
            source, target = ROOT / path, directory / path
            if target.exists() or not source.exists():
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            if source.is_dir():
                shutil.copytree(source, target)
            else:
                shutil.copy2(source, target)


def marked(mark: str) -> list[int]:
    """Processes whose environment carries ``mark``."""
    found: list[int] = []
    needle = f"{MARK}={mark}".encode()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            if needle in (entry / "environ").read_bytes().split(b"\0"):
                found.append(int(entry.name))
        except OSError:
            continue
    return found


def marked_alive(pids: list[int]) -> list[int]:
    """Which of ``pids`` still run (zombies count as ended)."""
    alive = []
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.append(pid)
    return alive


@dataclass
class Outcome:
    returncode: int | None  # None: still running when stopped (a server)
    output: str
    seconds: float
    left_behind: list[int]

    @property
    def traceback(self) -> bool:
        return any(t in self.output for t in TRACEBACK)


def run_script(script: str, cwd: Path, timeout: float, settle: float | None = None) -> Outcome:
    """Run bash ``script`` in its own process group.

    With ``settle``, the script is a server: it passes by still running ``settle``
    seconds later (returncode None).  Either way every process of it is stopped
    before this returns: SIGTERM to the group, SIGKILL after a grace period, then any
    process still marked (one that left the group) is killed and reported.
    """
    mark = uuid.uuid4().hex
    log = cwd / f".doctest-{mark}.log"
    start = time.monotonic()
    rc: int | None = None
    left: list[int] = []
    with log.open("wb") as out:
        proc = subprocess.Popen(
            ["bash", "-c", script],
            cwd=cwd,
            env=environment(mark),
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        try:
            try:
                rc = proc.wait(timeout=settle if settle is not None else timeout)
            except subprocess.TimeoutExpired:
                if settle is None:
                    rc = -999  # timed out
        finally:
            _stop_group(proc)
            deadline = time.monotonic() + 2.0
            while (left := marked(mark)) and time.monotonic() < deadline:
                time.sleep(0.1)
            for pid in left:
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.kill(pid, signal.SIGKILL)
            deadline = time.monotonic() + 5.0
            while marked_alive(left) and time.monotonic() < deadline:
                time.sleep(0.05)
    output = log.read_text(encoding="utf-8", errors="replace")
    log.unlink()
    return Outcome(rc, output, time.monotonic() - start, left)


def _stop_group(proc: subprocess.Popen[bytes]) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGTERM)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=5.0)
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    # Let the group's last members (children of a stopped server) end too.
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        try:
            os.killpg(proc.pid, 0)
        except OSError:
            return
        time.sleep(0.05)
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)


def is_server(text: str) -> bool:
    """Whether a command line starts a long-running server in the foreground."""
    statements = _statements(text)
    if not statements:
        return False
    words, sep = statements[-1]
    args = program(words)
    if args is None or sep == "&":
        return False
    path = subcommand(args)
    return bool(path) and path[0] in SERVERS


SESSION_RC = "__doctest_rc"
SESSION_BG = "__doctest_bg"
SESSION_UP = "__doctest_up"
SESSION_END = "__doctest_end"


def session_script(block: Block, prelude: list[str], directory: Path) -> str:
    """A session block as one bash script that reports each line's fate.

    Each foreground line's exit status is printed after it; a server (``... &``, or a
    server command in the foreground, sent to the background here) has its pid
    recorded, and after the last line and ``SETTLE`` seconds each is reported up or
    down.
    """
    provide("\n".join(t for _, t in block.lines), directory)
    out = [*prelude, "__doctest_pids=()"]
    for n, text in block.lines:
        body = strip_comment(text)
        if not body or (COMMAND.match(body) and is_synopsis(body)):
            continue  # a synopsis is checked, not run
        if is_server(text):
            body += " &"
        if body.endswith("&") and not body.endswith("&&"):
            out.append(body)
            out.append(f'echo "{SESSION_BG} {n} $!"; __doctest_pids+=("{n}:$!")')
        else:
            out.append(body)
            out.append(f'echo "{SESSION_RC} {n} $?"')
    out.append(f"sleep {SETTLE}")
    out.append(
        'for __p in "${__doctest_pids[@]}"; do '
        'if kill -0 "${__p#*:}" 2>/dev/null; then echo "' + SESSION_UP + ' ${__p%%:*} 1"; '
        'else echo "' + SESSION_UP + ' ${__p%%:*} 0"; fi; done'
    )
    out.append(f"echo {SESSION_END}")
    return "\n".join(out) + "\n"
