"""The docs are true: every command in README.md and docs/*.md works as written, and
every link and file reference resolves.

**Commands.**  Every command line of a code block (``collabtask ...``, ``$ collabtask
...``, ``python3 -m collabtask ...``, ``python3 fuzz/...``, ``sh scripts/...``,
``bash scripts/...``, ``EPOCH=...``) is one case, named ``file:line``.  A synopsis
(placeholders such as ``FILE``, ``LAT,LON``, ``[--json]``, ``...``) is checked
against ``collabtask.cli.build_parser()``: its subcommand exists and names only
options it has.  Anything else runs as written, with ``collabtask`` on PATH, in a
scratch directory per page holding a copy of examples/ (outputs such as out/, keys/,
team/ land there): it must not print a traceback, and must exit 0 -- or, in a
transcript (``$ cmd`` followed by its output) that shows an ``error:`` line, exit
non-zero and print that line.  Servers (console, router, team, node) pass by staying
up a few seconds; a block with a command sent to the background (``team ... &``) is a
session, run as one bash script in which every line must succeed.  Every process a
command starts is stopped when it is done.  tests/_doccommands.py has the details.

**Not run** is marked in the doc itself, on the line before the block (blank lines
between allowed)::

    <!-- not run: WHY -->

The marker's lines are then only parsed by the real argument parser (``$EPOCH``
substituted); WHY says why they cannot run here: hours of CPU, a real autopilot, or
the Quickstart's own commands, which CI runs anyway.  docs/index.md states the
convention for writers.

**Links.**  Every relative link and image in README.md and docs/*.md names a file of
the repository, and its ``#anchor`` a heading of that file (GitHub's slugs); every
path in inline code (``examples/...``, ``docs/...``, ``src/...``, ``tests/...``,
``scripts/...``, ``fuzz/...``, or a package path such as ``protocol/_node.py``,
which is under src/collabtask/) exists.  Globs and placeholders are skipped.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import pytest

import _doccommands as dc

COMMANDS = dc.all_commands()
TIMEOUT = 60.0  # seconds for one command that is not a server


class Pages:
    """One scratch directory per page, and which of its commands already ran there."""

    def __init__(self, base: Path) -> None:
        self.base = base
        self.dirs: dict[Path, Path] = {}
        self.ran: dict[Path, set[int]] = {}
        self.sessions: dict[tuple[Path, int], dc.Outcome] = {}

    def dir(self, page: Path) -> Path:
        if page not in self.dirs:
            self.dirs[page] = dc.scratch(self.base / page.stem)
            self.ran[page] = set()
        return self.dirs[page]


@pytest.fixture(scope="module")
def pages(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Pages]:
    yield Pages(tmp_path_factory.mktemp("docs"))


def _prelude(cmd: dc.Command) -> list[str]:
    """The page's earlier ``VAR=...`` lines (a block may use ``$EPOCH`` set above it)."""
    page = [c for c in COMMANDS if c.block.path == cmd.block.path]
    return dc.assignments(page, cmd.block.line)


def _run(cmd: dc.Command, cwd: Path) -> dc.Outcome:
    dc.provide(cmd.text, cwd)
    script = "\n".join([*_prelude(cmd), cmd.text]) + "\n"
    server = dc.is_server(cmd.text) and not cmd.expect
    return dc.run_script(script, cwd, TIMEOUT, settle=dc.SETTLE if server else None)


def _catch_up(cmd: dc.Command, pages: Pages) -> None:
    """Run the page's earlier plain commands first when this case runs alone (``-k``)."""
    cwd = pages.dir(cmd.block.path)
    for c in COMMANDS:
        if c.block.path != cmd.block.path or c.line >= cmd.line:
            continue
        if c.kind == "run" and c.line not in pages.ran[c.block.path] and not dc.is_server(c.text):
            _run(c, cwd)
            pages.ran[c.block.path].add(c.line)


def _show(out: dc.Outcome) -> str:
    tail = out.output[-4000:]
    return f"after {out.seconds:.1f} s, exit {out.returncode}; output:\n{tail}"


def _check(cmd: dc.Command, out: dc.Outcome) -> None:
    assert not out.left_behind, f"processes left behind: {out.left_behind}\n{_show(out)}"
    assert not out.traceback, f"a traceback\n{_show(out)}"
    assert out.returncode != -999, f"still running after {TIMEOUT:.0f} s\n{_show(out)}"
    if cmd.expect:
        assert out.returncode not in (0, None), f"the doc shows an error\n{_show(out)}"
        for line in cmd.expect:
            assert line in out.output, f"the doc's {line!r} is not what it printed\n{_show(out)}"
    elif dc.is_server(cmd.text):
        assert out.returncode is None, f"a server that did not stay up\n{_show(out)}"
    else:
        assert out.returncode == 0, _show(out)


def _session(cmd: dc.Command, pages: Pages) -> dc.Outcome:
    key = (cmd.block.path, cmd.block.line)
    if key not in pages.sessions:
        cwd = pages.dir(cmd.block.path)
        pages.sessions[key] = dc.run_script(
            dc.session_script(cmd.block, _prelude(cmd), cwd), cwd, TIMEOUT
        )
    return pages.sessions[key]


def _check_session(cmd: dc.Command, out: dc.Outcome) -> None:
    assert not out.left_behind, f"processes left behind: {out.left_behind}\n{_show(out)}"
    assert not out.traceback, f"a traceback\n{_show(out)}"
    assert dc.SESSION_END in out.output, f"the session did not finish\n{_show(out)}"
    rc = re.search(rf"^{dc.SESSION_RC} {cmd.line} (\d+)$", out.output, re.M)
    up = re.search(rf"^{dc.SESSION_UP} {cmd.line} (\d)$", out.output, re.M)
    assert rc or up, f"line {cmd.line} did not run\n{_show(out)}"
    if rc:
        assert rc.group(1) == "0", f"line {cmd.line} exited {rc.group(1)}\n{_show(out)}"
    if up:
        assert up.group(1) == "1", f"the server of line {cmd.line} did not stay up\n{_show(out)}"


def _params() -> list[object]:
    marks = {"run": [pytest.mark.slow], "session": [pytest.mark.slow]}
    return [pytest.param(c, id=c.id, marks=marks.get(c.kind, [])) for c in COMMANDS]


@pytest.mark.parametrize("cmd", _params())
def test_doc_command(cmd: dc.Command, pages: Pages) -> None:
    if cmd.kind == "synopsis":
        assert not dc.check_synopsis(cmd.text)
    elif cmd.kind == "parse":  # with the page's $EPOCH, if an earlier block sets it
        assert not dc.check_parse("; ".join([*_prelude(cmd), cmd.text]), {})
    elif cmd.kind == "session":
        _check_session(cmd, _session(cmd, pages))
    else:
        _catch_up(cmd, pages)
        out = _run(cmd, pages.dir(cmd.block.path))
        pages.ran[cmd.block.path].add(cmd.line)
        _check(cmd, out)


BROKEN = """\
```sh
collabtask --version | costs
```

```
$ collabtask sim examples/no-such.toml
collabtask sim: error: not what it says
```

```sh
collabtask console --scenario examples/no-such.toml &
sleep 1
```

```sh
collabtask sim examples/three-phase.toml --no-such-option
```
"""


@pytest.mark.slow
def test_a_broken_page_fails(tmp_path: Path) -> None:
    # The harness can fail: a pipe pasted as a command, an error the transcript
    # promises but the command does not print, a server that does not stay up, an
    # unknown option.
    page = tmp_path / "broken.md"
    page.write_text(BROKEN, encoding="utf-8")
    cmds = dc.commands(page)
    assert [c.kind for c in cmds] == ["run", "run", "session", "run"]
    cwd = dc.scratch(tmp_path / "scratch")
    why = ["exit 127", "is not what it printed", "did not stay up", "exit 2"]
    for cmd, reason in zip(cmds, why, strict=True):
        with pytest.raises(AssertionError, match=reason):
            if cmd.kind == "session":
                block = cmd.block
                _check_session(cmd, dc.run_script(dc.session_script(block, [], cwd), cwd, 30))
            else:
                _check(cmd, _run(cmd, cwd))


def test_no_process_is_left_behind(tmp_path: Path) -> None:
    out = dc.run_script("setsid sleep 60 &\nsleep 0.5\n", tmp_path, 10)
    assert out.returncode == 0 and len(out.left_behind) == 1
    assert not dc.marked_alive(out.left_behind)


def test_commands_are_found() -> None:
    # Guards the extraction itself: a change of the docs' conventions that made it
    # find nothing would make every other case pass vacuously.
    kinds = {c.kind for c in COMMANDS}
    assert {"synopsis", "parse", "session", "run"} <= kinds
    assert len(COMMANDS) > 50
    assert all(c.block.marker for c in COMMANDS if c.kind == "parse")


def test_synopsis_check_finds_unknown_commands_and_options() -> None:
    assert dc.check_synopsis("collabtask sim FILE [--json]") == []
    assert dc.check_synopsis("collabtask sim FILE [--jsonn]") == [
        "collabtask sim: no option --jsonn"
    ]
    assert dc.check_synopsis("collabtask bench sym [--json]")
    assert dc.check_synopsis("collabtask bench [--json]")


def test_parse_check_uses_the_real_parser() -> None:
    assert (
        dc.check_parse('EPOCH=$(date +%s); collabtask team --size 4 --epoch "$EPOCH" &', {}) == []
    )
    assert dc.check_parse("collabtask team --size 4 --no-such-option", {})
    assert dc.check_parse("sh scripts/no-such-script.sh", {})


# -- links and file references ------------------------------------------------------------

LINK = re.compile(r"!?\[(?P<text>[^\]]*)\]\((?P<target>[^)\s]+)(?:\s+\"[^\"]*\")?\)")
CODE_SPAN = re.compile(r"(`+)(?P<code>.+?)\1")
TOP = ("examples", "docs", "src", "tests", "scripts", "fuzz", "ros2")
"""Top-level folders of the repository (a path starting with one is from the top; `ros2/`
is the colcon package, not the `collabtask.ros2` module)."""
PACKAGE = dc.ROOT / "src" / "collabtask"


def _prose(path: Path) -> list[tuple[int, str]]:
    """The lines of a page outside fenced and indented code blocks."""
    code: set[int] = set()
    for b in dc.blocks(path):
        code.update(n + k for n, text in b.lines for k in range(text.count("\n") + 1))
    lines = path.read_text(encoding="utf-8").split("\n")
    out: list[tuple[int, str]] = []
    fenced = False
    for n, text in enumerate(lines, 1):
        if re.match(r"^\s*(```|~~~)", text):
            fenced = not fenced
            continue
        if not fenced and n not in code:
            out.append((n, text))
    return out


def slug(heading: str) -> str:
    """GitHub's anchor for a heading."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)
    text = text.replace("`", "").replace("*", "")
    text = re.sub(r"<[^>]+>", "", text)
    text = re.sub(r"[^\w\- ]", "", text.strip().lower())
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    seen: dict[str, int] = {}
    out: set[str] = set()
    for _, text in _prose(path):
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", text)
        if m:
            base = slug(m.group(1))
            k = seen.get(base, 0)
            seen[base] = k + 1
            out.add(base if k == 0 else f"{base}-{k}")
        out.update(re.findall(r"<a\s+(?:id|name)=\"([^\"]+)\"", text))
    return out


def _links() -> list[object]:
    found = []
    for page in dc.DOCS:
        for n, text in _prose(page):
            text = CODE_SPAN.sub("", text)
            for m in LINK.finditer(text):
                target = m.group("target").strip("<>")
                if re.match(r"^[a-z][a-z0-9+.-]*:", target):
                    continue  # https:, mailto:
                rel = page.relative_to(dc.ROOT)
                found.append(pytest.param(page, target, id=f"{rel}:{n}:{target}"))
    return found


@pytest.mark.parametrize(("page", "target"), _links())
def test_doc_link_resolves(page: Path, target: str) -> None:
    name, _, anchor = target.partition("#")
    file = (page.parent / name).resolve() if name else page
    assert file.exists(), f"{name}: no such file"
    assert dc.ROOT in file.parents, f"{name}: outside the repository"
    if anchor and file.suffix == ".md":
        assert anchor in anchors(file), f"#{anchor}: no such heading in {file.name}"


def _path(word: str) -> Path | None:
    """The file an inline-code word names, or None if it names none we can check."""
    word = word.strip("()[],.;:'\"")
    if any(ch in word for ch in "*?{}<>$") or "..." in word:
        return None
    if re.fullmatch(r"[\w.-]+\.py", word):  # a module named alone: somewhere in the tree
        found = [p for p in dc.ROOT.rglob(word) if not {".git", ".venv"} & set(p.parts)]
        return found[0] if found else dc.ROOT / word
    if "/" not in word:
        return None
    if re.search(r"(?<![\w])[A-Z][A-Z0-9_]*(?![\w])", word) or word.startswith("/"):
        return None  # a placeholder (DIR, FILE) or an absolute path (/tmp/...)
    first = word.split("/", 1)[0]
    if first in TOP:
        return dc.ROOT / word.split("#")[0].split(":")[0]
    if (PACKAGE / first).is_dir() and re.search(r"\.\w+$|/$", word):
        return PACKAGE / word.split(":")[0]
    return None


PROSE_PATH = re.compile(rf"(?<![\w/.-])((?:{'|'.join(TOP)})/[\w./-]*\w/?|[\w-]+\.md)(?![\w/])")


def _references() -> list[object]:
    """Paths in inline code, and paths and page names (``DESIGN.md``) in the prose."""
    found = []
    for page in dc.DOCS:
        rel = page.relative_to(dc.ROOT)
        for n, text in _prose(page):
            for m in CODE_SPAN.finditer(text):
                for word in m.group("code").split():
                    if (path := _path(word)) is not None:
                        found.append(pytest.param(page, path, id=f"{rel}:{n}:{word}"))
            prose = LINK.sub(lambda m: m.group("text"), CODE_SPAN.sub(" ", text))
            for m in PROSE_PATH.finditer(prose):
                word = m.group(1)
                if (path := _path(word)) is not None or word.endswith(".md"):
                    found.append(pytest.param(page, path or Path(word), id=f"{rel}:{n}:{word}"))
    return found


@pytest.mark.parametrize(("page", "path"), _references())
def test_doc_file_reference_exists(page: Path, path: Path) -> None:
    if not path.is_absolute():  # a page named in the prose: beside it, or at the top
        places = [page.parent / path, dc.ROOT / path, dc.ROOT / "docs" / path]
        assert any(p.exists() for p in places), f"{path}: no such page"
    else:
        assert path.exists(), f"{path.relative_to(dc.ROOT)}: no such file"


def test_references_are_found() -> None:
    assert len(_links()) > 20 and len(_references()) > 20
    assert slug("Coupled missions under faults") == "coupled-missions-under-faults"
    assert slug("Claims 1–3, `checked`") == "claims-13-checked"
