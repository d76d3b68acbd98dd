"""A one-line progress bar of a sweep on a terminal (:class:`SweepProgress`)."""

from __future__ import annotations

import math
import sys
from typing import TextIO

from .report import SweepReport

__all__ = ["SweepProgress"]


class SweepProgress:
    """A one-line progress bar (runs done, failed, remaining, ETA) on a
    terminal stream; silent on anything else (logs, pipes)."""

    def __init__(self, stream: TextIO | None = None, enabled: bool = True) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self._shown = False
        self._width = 0

    def __call__(self, report: SweepReport) -> None:
        if not self.enabled:
            return
        todo = report.total - report.recorded_before
        frac = report.done / todo if todo else 1.0
        width = 24
        bar = "#" * int(width * frac) + "-" * (width - int(width * frac))
        rate = report.rate
        eta = report.remaining / rate if rate and math.isfinite(rate) and rate > 0 else float("nan")
        eta_text = f"{eta:5.0f} s" if math.isfinite(eta) else "    ? s"
        text = (
            f"sweep [{bar}] {report.done}/{todo} done, {report.failed} failed, "
            f"{report.remaining} left, {rate if math.isfinite(rate) else 0.0:5.2f} runs/s, eta {eta_text}"
        )
        self.stream.write("\r" + text.ljust(self._width))
        self._width = len(text)
        self.stream.flush()
        self._shown = True

    def close(self) -> None:
        if self._shown:
            self.stream.write("\n")
            self.stream.flush()
            self._shown = False
