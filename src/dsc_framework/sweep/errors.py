"""The sweep's own exception."""

from __future__ import annotations

from ..errors import DSCError

__all__ = ["SweepError"]


class SweepError(DSCError, RuntimeError):
    """A sweep cannot go on (a worker died, the results file is not this sweep's ...)."""
