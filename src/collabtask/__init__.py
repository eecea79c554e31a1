"""collabtask: collaborative tasking of tightly constrained multi-robot missions.

An implementation of the Collaborative Tasking Protocol (CTP) and Module (CTM)
of MacKenzie (2003).  See ``docs/`` for the architecture.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
