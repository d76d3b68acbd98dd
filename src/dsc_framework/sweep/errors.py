"""The sweep's own exception."""

from __future__ import annotations

from ..errors import SweepError

__all__ = ["SweepError"]
