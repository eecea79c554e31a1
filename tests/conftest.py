"""Suite-wide fixtures."""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator

import pytest
from hypothesis import settings

# The suite's property tests run the same examples on every run (no search that
# could find a new counterexample in CI, no example database left behind); set
# HYPOTHESIS_PROFILE=explore to search widely on a machine of your own.
settings.register_profile("repeatable", derandomize=True, database=None)
settings.register_profile("explore", max_examples=2000, database=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))


@pytest.fixture(autouse=True)
def _restore_collabtask_logger() -> Iterator[None]:
    # Commands run in-process (``collabtask.cli.main``) point the package's logger at
    # the stderr of their test and stop it propagating; later tests would then log to a
    # closed stream and ``caplog`` would see nothing.  Each test starts as configured.
    logger = logging.getLogger("collabtask")
    saved = (logger.handlers[:], logger.level, logger.propagate)
    yield
    logger.handlers[:], logger.level, logger.propagate = saved[0], saved[1], saved[2]
