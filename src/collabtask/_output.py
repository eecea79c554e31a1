"""Where the commands print their tables.

On a terminal a table takes the terminal's width (rich folds a cell that does
not fit onto a second line rather than cut it); into a pipe or a file it takes
the width it needs, up to :data:`PIPED_WIDTH`: rich would otherwise assume 80
columns and cut cells short with an ellipsis (``collabtask bench costs | cat``).
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rich.console import Console

__all__ = ["PIPED_WIDTH", "table_console"]

PIPED_WIDTH = 240
"""Columns a table may take when the output is not a terminal."""


def table_console(*, stderr: bool = False) -> Console:
    """A rich console for tables on stdout (or stderr)."""
    from rich.console import Console

    stream = sys.stderr if stderr else sys.stdout
    return Console(stderr=stderr, width=None if stream.isatty() else PIPED_WIDTH)
