"""The single error type of the tasking language."""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["TaskLanguageError"]


class TaskLanguageError(ValueError):
    """A task-language file, a task name or a decomposition request is invalid.

    The message names the file, the entry and the field path, and says what
    was expected, e.g. ``tasks.toml: template "three-phase" coupling[1].lo:
    expected a number, got "x"``.  When a load finds several problems they are
    all reported: one per line in the message, and one per item in
    :attr:`problems`.
    """

    problems: tuple[str, ...]
    """Every problem found, each a complete one-line message."""

    def __init__(self, problems: str | Sequence[str]) -> None:
        items = (problems,) if isinstance(problems, str) else tuple(problems)
        if not items:
            raise ValueError("TaskLanguageError needs at least one problem")
        self.problems = items
        super().__init__("\n".join(items))
