"""The counts of a sweep session (:class:`SweepReport`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["SweepReport"]


@dataclass
class SweepReport:
    """Counts of a sweep session.

    Attributes:
        total: runs in the sweep.
        recorded_before: runs already in the results file (skipped with --resume).
        done, ok, failed: runs finished in this session (failed: status "failed" or "error").
        elapsed: wall time of this session [s].
        interrupted: Ctrl-C stopped the session.
        abandoned: unfinished runs left at a second Ctrl-C (not recorded).
        dropped: trailing partial lines removed from the results file.
        results: the results file.
        executor: what ran the runs.
    """

    total: int
    recorded_before: int = 0
    done: int = 0
    ok: int = 0
    failed: int = 0
    elapsed: float = 0.0
    interrupted: bool = False
    abandoned: int = 0
    dropped: int = 0
    results: Path = field(default_factory=Path)
    executor: str = ""

    @property
    def remaining(self) -> int:
        return self.total - self.recorded_before - self.done

    @property
    def rate(self) -> float:
        """Runs per second of wall time in this session."""
        return self.done / self.elapsed if self.elapsed > 0 else float("nan")

    def line(self) -> str:
        """The final one-line summary."""
        state = "interrupted" if self.interrupted else ("complete" if self.remaining == 0 else "incomplete")
        extra = f"; {self.recorded_before} recorded before" if self.recorded_before else ""
        extra += f"; dropped {self.dropped} partial line(s)" if self.dropped else ""
        return (
            f"sweep {state}: {self.done} runs ({self.ok} ok, {self.failed} failed) in {self.elapsed:.1f} s "
            f"({self.rate:.2f} runs/s, {self.executor}){extra}; {self.remaining} of {self.total} left; "
            f"results {self.results}"
        )
