"""The results file: one CSV line per finished run (:data:`COLUMNS`), appended
and fsynced by the parent alone; reading it, and repairing a torn last line."""

from __future__ import annotations

import csv
import io
import os
import re
from collections.abc import Sequence
from pathlib import Path

from ..fileio import atomic_path
from .errors import SweepError

__all__ = ["COLUMNS", "METRIC_COLUMNS", "SETTING_COLUMNS", "STATUSES", "read_results"]

#: Settings columns of the results file.
SETTING_COLUMNS = (
    "run_id",
    "status",
    "message",
    "controller",
    "gains",
    "disturbance_kind",
    "disturbance_scale",
    "disturbance",
    "load_mass",
    "load_mu",
    "link_mass",
    "link_com",
    "link_inertia",
    "joint_damping",
    "seed",
    "draw",
    "plant_factors",
)
#: Metric columns: whole run unless "steady_" (after the scenario's transient window).
#: Per-joint figures are reduced: max over joints, except the torque total variation (summed).
METRIC_COLUMNS = (
    "max_joint_error_rad",
    "rms_joint_error_rad",
    "max_tip_error_m",
    "peak_torque_Nm",
    "torque_tv_Nm",
    "control_energy",
    "max_friction_use",
    "slip_ticks",
    "steady_max_tip_error_m",
    "steady_rms_joint_error_rad",
    "steady_torque_tv_Nm",
    "diverged_at_s",
    "wall_time_s",
)
COLUMNS = SETTING_COLUMNS + METRIC_COLUMNS
#: Run statuses: finished, diverged or rejected (DSCError), unexpected exception.
STATUSES = ("ok", "failed", "error")


def clean_field(text: str, limit: int = 500) -> str:
    """A message as one CSV field on one line."""
    one = " ".join(str(text).split())
    return one if len(one) <= limit else one[: limit - 3] + "..."


def csv_line(values: Sequence[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue()


def _parse_line(line: str) -> list[str] | None:
    try:
        rows = list(csv.reader([line]))
    except csv.Error:
        return None
    return rows[0] if len(rows) == 1 else None


_RUN_ID_RE = re.compile(r"^[0-9a-f]{16}$")


def _valid_row(fields: list[str] | None) -> bool:
    return (
        fields is not None
        and len(fields) == len(COLUMNS)
        and bool(_RUN_ID_RE.match(fields[0]))
        and fields[1] in STATUSES
    )


def recover(path: Path) -> tuple[list[dict[str, str]], int]:
    """Read a results file, dropping a trailing partial line (a crash in the
    middle of a write) by rewriting the file atomically without it.

    Returns the recorded rows and how many trailing lines were dropped.
    Raises :class:`SweepError` for a header that is not :data:`COLUMNS` or a
    corrupt line before the last one.
    """
    data = path.read_bytes()
    complete, sep, tail = data.rpartition(b"\n")
    kept = complete + sep
    dropped = 1 if tail else 0
    lines = kept.decode("utf-8", errors="replace").split("\n")[:-1] if kept else []
    if lines and _parse_line(lines[0]) != list(COLUMNS):
        raise SweepError(f"{path}: its header is not this version's results header; use another --out")
    rows: list[dict[str, str]] = []
    body = lines[1:]
    for i, line in enumerate(body):
        fields = _parse_line(line)
        if not _valid_row(fields):
            if i == len(body) - 1:  # the last line: a torn write whose newline reached the disk
                dropped += 1
                body = body[:-1]
                break
            raise SweepError(
                f"{path}, line {i + 2}: corrupt row (not {len(COLUMNS)} fields of a run); "
                "repair or delete that line, then --resume"
            )
        assert fields is not None
        rows.append(dict(zip(COLUMNS, fields, strict=True)))
    if dropped or not lines:
        text = csv_line(COLUMNS) + "".join(line + "\n" for line in body)
        with atomic_path(path) as tmp:
            with open(tmp, "w", encoding="utf-8", newline="") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())
        fsync_dir(path.parent)
    return rows, dropped


def fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - not on every platform
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


class ResultsWriter:
    """Appends one line at a time: a single write, then fsync."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fd = os.open(path, os.O_WRONLY | os.O_APPEND)

    def append(self, row: dict[str, str]) -> None:
        data = csv_line([clean_field(row.get(c, ""), 10_000) for c in COLUMNS]).encode("utf-8")
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        os.fsync(self._fd)

    def close(self) -> None:
        os.close(self._fd)


def read_results(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    """The rows of a results file (a trailing partial line is ignored, not removed)."""
    data = Path(path).read_bytes()
    lines = data.decode("utf-8", errors="replace").split("\n")
    if not data.endswith(b"\n"):
        lines = lines[:-1]
    rows = []
    for line in lines[1:]:
        fields = _parse_line(line) if line else None
        if _valid_row(fields):
            assert fields is not None
            rows.append(dict(zip(COLUMNS, fields, strict=True)))
    return rows
