"""Every validation error of the task language names the file, the entry and the field."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from collabtask.tasks import TaskLanguageError, TaskLibrary

# Two kinds every template case below can use: one with headings, one without.
KINDS = """
[kinds.k]
capabilities = ["sensor"]
[kinds.g]
axes = ["time"]
"""


def _load_error(tmp_path: Path, text: str, *, with_kinds: bool = True) -> TaskLanguageError:
    path = tmp_path / "tasks.toml"
    path.write_text((KINDS if with_kinds else "") + text, encoding="utf-8")
    with pytest.raises(TaskLanguageError) as info:
        TaskLibrary.load(path)
    return info.value


def _template(body: str, name: str = "t") -> str:
    return f"[templates.{name}]\n{body}\n"


TWO_ROLES = 'roles = [{ name = "a", kind = "k" }, { name = "b", kind = "k" }]\n'

KIND_CASES = [
    ('[kinds.x]\nt_peer = "x"', 'kind "x" t_peer: expected a number > 0, got "x"'),
    ("[kinds.x]\nt_peer = -1", 'kind "x" t_peer: expected a number > 0, got -1'),
    ("[kinds.x]\nt_peer = inf", 'kind "x" t_peer: expected a finite number, got inf'),
    ("[kinds.x]\nduration = -2.5", 'kind "x" duration: expected a number >= 0, got -2.5'),
    ("[kinds.x]\nduration = inf", 'kind "x" duration: expected a finite number, got inf'),
    ('[kinds.x]\ncolour = "red"', 'kind "x" colour: unknown field'),
    (
        '[kinds.x]\naxes = ["time", "speed"]',
        'kind "x" axes[1]: expected "time" or "heading", got "speed"',
    ),
    ('[kinds.x]\naxes = ["time", "time"]', 'kind "x" axes[1]: duplicate axis "time"'),
    ('[kinds.x]\naxes = ["heading"]', 'kind "x" axes: must include "time"'),
    ("[kinds.x]\naxes = [3]", 'kind "x" axes[0]: expected a string, got 3'),
    (
        "[kinds.x]\nconsumes = { fuel = -1 }",
        'kind "x" consumes.fuel: expected a finite number >= 0, got -1',
    ),
    (
        '[kinds.x]\nconsumes = { fuel = "lots" }',
        'kind "x" consumes.fuel: expected a finite number >= 0, got "lots"',
    ),
    (
        "[kinds.x]\nconsumes = { fuel = true }",
        'kind "x" consumes.fuel: expected a finite number >= 0, got true',
    ),
    ("[kinds.x]\nconsumes = 1", 'kind "x" consumes: expected a table, got 1'),
    ("[kinds.x]\npriority = 1.5", 'kind "x" priority: expected an integer, got 1.5'),
    (
        '[kinds.x]\ncapabilities = "sensor"',
        'kind "x" capabilities: expected an array, got "sensor"',
    ),
    (
        '[kinds.x]\ncapabilities = [""]',
        'kind "x" capabilities[0]: expected a string of length >= 1, got ""',
    ),
    ('[kinds."bad name"]', 'kind "bad name": invalid name "bad name"'),
    ("kinds = 3", "kinds: expected a table, got 3"),
    ("[kinds]\nx = 3", 'kind "x": expected a table, got 3'),
    ("[stuff]\nx = 1", 'unknown top-level table "stuff"'),
    ("[kinds.x\n", "invalid TOML"),
]

TEMPLATE_CASES = [
    (
        _template(
            TWO_ROLES
            + 'coupling = [{ type = "distinct" }, { type = "offset", first = "a", second = "b", lo = "x", hi = 6 }]'
        ),
        'template "t" coupling[1].lo: expected a number, got "x"',
    ),
    (
        _template(
            TWO_ROLES
            + 'coupling = [{ type = "heading-separation", roles = ["a", "b"], min_deg = "x" }]'
        ),
        'template "t" coupling[0].min_deg: expected a number >= 0 and <= 180, got "x"',
    ),
    (
        _template(TWO_ROLES + 'coupling = [{ first = "a", second = "b", lo = 1, hi = 2 }]'),
        'template "t" coupling[0].type: missing (this field is required)',
    ),
    (
        _template(TWO_ROLES + 'coupling = [{ type = "sideways" }]'),
        'template "t" coupling[0].type: expected one of "offset", "simultaneous", "heading-separation", "distinct", "window", got "sideways"',
    ),
    (
        _template(
            TWO_ROLES + 'coupling = [{ type = "offset", first = "a", second = "b", lo = 1 }]'
        ),
        'template "t" coupling[0].hi: missing (this field is required)',
    ),
    (
        _template(TWO_ROLES + 'coupling = [{ type = "distinct", colour = 1 }]'),
        'template "t" coupling[0].colour: unknown field',
    ),
    (
        _template(TWO_ROLES + "coupling = 3"),
        'template "t" coupling: expected an array, got 3',
    ),
    (
        _template('roles = [{ name = "a", kind = "k" }, { name = "b", kind = "nope" }]'),
        'template "t" roles[1].kind: unknown kind "nope"',
    ),
    (
        _template('roles = [{ name = "a" }]'),
        'template "t" roles[0].kind: missing (this field is required)',
    ),
    (
        _template('roles = [{ name = "a", kind = "k", t_peer = "x" }]'),
        'template "t" roles[0].t_peer: expected a number > 0, got "x"',
    ),
    (
        _template('roles = [{ name = "a", kind = "k", duration = inf }]'),
        'template "t" roles[0].duration: expected a finite number, got inf',
    ),
    (
        _template('roles = [{ name = "a b", kind = "k" }]'),
        'template "t" roles[0].name: invalid name "a b"',
    ),
    (
        _template(
            TWO_ROLES
            + 'coupling = [{ type = "offset", first = "c", second = "b", lo = 1, hi = 2 }]'
        ),
        'template "t" coupling[0].first: unknown role "c" (roles: a, b)',
    ),
    (
        _template(
            TWO_ROLES
            + 'coupling = [{ type = "offset", first = "a", second = "a", lo = 1, hi = 2 }]'
        ),
        'template "t" coupling[0].second: must differ from first',
    ),
    (
        _template(TWO_ROLES + 'coupling = [{ type = "distinct", roles = ["a", "c"] }]'),
        'template "t" coupling[0].roles[1]: unknown role "c"',
    ),
    (
        _template(TWO_ROLES + 'coupling = [{ type = "distinct", roles = ["a", "a"] }]'),
        'template "t" coupling[0].roles[1]: role "a" listed twice',
    ),
    (
        _template(TWO_ROLES + 'coupling = [{ type = "simultaneous", roles = ["a"], within = 1 }]'),
        'template "t" coupling[0].roles: expected at least 2 roles, got 1',
    ),
    (
        _template(
            TWO_ROLES + 'coupling = [{ type = "simultaneous", roles = ["a", "b"], within = -1 }]'
        ),
        'template "t" coupling[0].within: expected a number >= 0, got -1',
    ),
    (
        _template(
            TWO_ROLES
            + 'coupling = [{ type = "offset", first = "a", second = "b", lo = 6, hi = 4 }]'
        ),
        'template "t" coupling[0].lo: expected a number <= hi (4), got 6',
    ),
    (
        _template(TWO_ROLES + 'coupling = [{ type = "window", lo = 50, hi = 10 }]'),
        'template "t" coupling[0].lo: expected a number <= hi (10), got 50',
    ),
    (
        _template(
            TWO_ROLES
            + 'coupling = [{ type = "offset", first = "a", second = "b", lo = nan, hi = 4 }]'
        ),
        'template "t" coupling[0] lo: expected a finite number, got nan',
    ),
    (
        _template(
            TWO_ROLES
            + 'coupling = [{ type = "heading-separation", roles = ["a", "b"], min_deg = 200 }]'
        ),
        'template "t" coupling[0].min_deg: expected a number <= 180, got 200',
    ),
    (
        _template(
            'roles = [{ name = "a", kind = "k" }, { name = "b", kind = "g" }]\n'
            'coupling = [{ type = "heading-separation", roles = ["a", "b"], min_deg = 90 }]'
        ),
        'template "t" coupling[0].roles[1]: role "b" has kind "g", which takes no heading axis',
    ),
    (
        _template('roles = [{ name = "a", kind = "k" }, { name = "a", kind = "g" }]'),
        'template "t" roles[1].name: duplicate role "a" (also roles[0])',
    ),
    (_template("roles = []"), 'template "t" roles: expected at least one role, got none'),
    (
        _template('description = "nothing to do"'),
        'template "t" roles: expected at least one role, got none',
    ),
    (
        _template(
            TWO_ROLES
            + 'coupling = [{ type = "offset", first = "a", second = "b", lo = 4, hi = 6 },'
            ' { type = "offset", first = "b", second = "a", lo = 4, hi = 6 }]'
        ),
        'template "t" coupling: the time offsets and windows contradict each other',
    ),
    (
        _template(
            TWO_ROLES + "deadline = 10\n"
            'coupling = [{ type = "offset", first = "a", second = "b", lo = 20, hi = 30 }]'
        ),
        'template "t" coupling: the time offsets and windows contradict each other',
    ),
    (_template(TWO_ROLES + "horizon = 0"), 'template "t" horizon: expected a number > 0, got 0'),
    (
        _template(TWO_ROLES + "deadline = inf"),
        'template "t" deadline: expected a finite number, got inf',
    ),
    (
        _template(TWO_ROLES + "priority = 1.5"),
        'template "t" priority: expected an integer, got 1.5',
    ),
    (
        _template('roles = [{ name = "a", kind = "k" }]', name="k"),
        'template "k": name already used by kind "k"',
    ),
    (_template(TWO_ROLES, name='"bad/name"'), 'template "bad/name": invalid name "bad/name"'),
]


def _assert_problem(tmp_path: Path, err: TaskLanguageError, expected: str) -> None:
    path = str(tmp_path / "tasks.toml")
    matching = [p for p in err.problems if expected in p]
    assert matching, f"no problem contains {expected!r}; got {err.problems!r}"
    assert all(p.startswith(path + ":") for p in matching)


@pytest.mark.parametrize(("text", "expected"), KIND_CASES)
def test_kind_error_names_file_entry_and_field(tmp_path: Path, text: str, expected: str) -> None:
    _assert_problem(tmp_path, _load_error(tmp_path, text, with_kinds=False), expected)


@pytest.mark.parametrize(("text", "expected"), TEMPLATE_CASES)
def test_template_error_names_file_entry_and_field(
    tmp_path: Path, text: str, expected: str
) -> None:
    _assert_problem(tmp_path, _load_error(tmp_path, text), expected)


def test_every_broken_entry_is_reported_in_one_error(tmp_path: Path) -> None:
    err = _load_error(
        tmp_path,
        '[kinds.x]\nt_peer = "slow"\n[kinds.y]\npriority = "high"\n'
        + _template('roles = [{ name = "a", kind = "nope" }]'),
    )
    assert len(err.problems) == 3
    assert str(err) == "\n".join(err.problems)
    assert isinstance(err, ValueError)


def test_missing_file_is_a_task_language_error(tmp_path: Path) -> None:
    missing = tmp_path / "absent.toml"
    with pytest.raises(TaskLanguageError, match=r"absent\.toml: cannot read"):
        TaskLibrary.load(missing)


def test_non_utf8_file_is_a_task_language_error(tmp_path: Path) -> None:
    path = tmp_path / "latin1.toml"
    path.write_bytes(b'[kinds.x]\ndescription = "caf\xe9"\n')
    with pytest.raises(TaskLanguageError, match=r"latin1\.toml: not UTF-8"):
        TaskLibrary.load(path)


def test_unknown_kind_names_the_file_of_the_template_not_of_the_kinds(tmp_path: Path) -> None:
    (tmp_path / "a_kinds.toml").write_text(KINDS, encoding="utf-8")
    (tmp_path / "b_templates.toml").write_text(
        _template('roles = [{ name = "a", kind = "zz" }]'), encoding="utf-8"
    )
    with pytest.raises(TaskLanguageError) as info:
        TaskLibrary.load(tmp_path)
    (problem,) = info.value.problems
    assert problem.startswith(str(tmp_path / "b_templates.toml") + ': template "t" roles[0].kind')


def test_extended_library_reports_errors_in_the_added_file(tmp_path: Path) -> None:
    path = tmp_path / "extra.toml"
    path.write_text(_template('roles = [{ name = "v", kind = "verify", priority = "x" }]'))
    with pytest.raises(TaskLanguageError) as info:
        TaskLibrary.default().extended(path)
    assert info.value.problems == (
        f'{path}: template "t" roles[0].priority: expected an integer, got "x"',
    )


def test_task_language_error_needs_a_problem() -> None:
    with pytest.raises(ValueError, match="at least one problem"):
        TaskLanguageError([])


def test_a_window_that_closes_before_it_opens_is_refused_in_words() -> None:
    lib = TaskLibrary.default()
    with pytest.raises(TaskLanguageError, match="leaves no time before the deadline"):
        lib.decompose("verify", (0.0, 0.0), now=0.0, params={"not_before": 60, "deadline": 30})
    with pytest.raises(
        TaskLanguageError, match=r"params.not_before: expected a finite number >= 0"
    ):
        lib.decompose("verify", (0.0, 0.0), now=0.0, params={"not_before": -1})
    window = lib.decompose("verify", (0.0, 0.0), now=5.0, params={"not_before": 10}).constraints
    assert [(c.lo, c.hi) for c in window] == [(15.0, math.inf)]
