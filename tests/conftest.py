"""Suite-wide fixtures."""

from __future__ import annotations

import logging
from collections.abc import Iterator

import pytest


@pytest.fixture(autouse=True)
def _restore_collabtask_logger() -> Iterator[None]:
    # Commands run in-process (``collabtask.cli.main``) point the package's logger at
    # the stderr of their test and stop it propagating; later tests would then log to a
    # closed stream and ``caplog`` would see nothing.  Each test starts as configured.
    logger = logging.getLogger("collabtask")
    saved = (logger.handlers[:], logger.level, logger.propagate)
    yield
    logger.handlers[:], logger.level, logger.propagate = saved[0], saved[1], saved[2]
