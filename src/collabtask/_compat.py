"""What differs between the Python versions collabtask supports (3.10 and later).

Python 3.10 is the Python of ROS 2 Humble (Ubuntu 22.04), an LTS distribution
our users run; ``tomllib`` joined the standard library in 3.11, and ``tomli``
is the same parser published for older Pythons.
"""

from __future__ import annotations

import sys

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised by the 3.10 CI job
    import tomli as tomllib

__all__ = ["tomllib"]
