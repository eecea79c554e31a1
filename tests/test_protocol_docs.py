"""docs/protocol.md draws the state diagrams from the code's tables; they must not drift."""

from __future__ import annotations

from pathlib import Path

import pytest

from collabtask.protocol import mermaid
from collabtask.protocol._state import ROLES

DOC = Path(__file__).resolve().parent.parent / "docs" / "protocol.md"


@pytest.mark.parametrize("role", sorted(ROLES))
def test_protocol_doc_shows_each_roles_table_as_generated(role: str) -> None:
    assert mermaid(role) in DOC.read_text()
