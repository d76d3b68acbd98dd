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

__all__ = [
    "COLUMNS",
    "METRIC_COLUMNS",
    "SETTING_COLUMNS",
    "STATUSES",
    "ResultsWriter",
    "check_rows",
    "clean_field",
    "csv_line",
    "fsync_dir",
    "read_results",
    "recover",
]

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
    "load_mass_factor",
    "load_mu_factor",
    "link_mass_factor",
    "link_com_factor",
    "link_inertia_factor",
    "joint_damping_factor",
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
    middle of a write: no newline, or a NUL-filled line - the file extended
    before its data reached the disk) by rewriting the file atomically without it.

    Returns the recorded rows (row ``i`` is on line ``i + 2``) and how many
    trailing lines were dropped. Raises :class:`SweepError` for a header that
    is not :data:`COLUMNS` or any other line that is not a run's row.
    """
    data = path.read_bytes()
    complete, sep, tail = data.rpartition(b"\n")
    kept = complete + sep
    dropped = 1 if tail else 0
    lines = kept.decode("utf-8", errors="replace").split("\n")[:-1] if kept else []
    if lines and _parse_line(lines[0]) != list(COLUMNS):
        raise SweepError(f"{path}: its header is not this version's results header; use another --out")
    body = lines[1:]
    if body and not body[-1].strip("\0"):  # an empty or NUL-filled last line (a crash): no data lost
        body = body[:-1]
        dropped += 1
    rows: list[dict[str, str]] = []
    for i, line in enumerate(body):
        fields = _parse_line(line)
        if not _valid_row(fields):
            raise SweepError(
                f"{path}, line {i + 2}: corrupt row (not {len(COLUMNS)} fields of a run: {clean_field(line, 60)!r}); "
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


def check_rows(rows: list[dict[str, str]], expected: dict[str, dict[str, str]], path: Path) -> None:
    """Check recorded rows (from :func:`recover`) against the sweep's runs:
    ``expected`` maps each run id to its settings columns. Raises
    :class:`SweepError` naming the line for a run that is not the sweep's (the
    sweep file changed since it was recorded), a settings column that is not
    the run's (an edit), or a metric that is not a number."""
    foreign = [(i, r["run_id"]) for i, r in enumerate(rows) if r["run_id"] not in expected]
    if foreign:
        i, run_id = foreign[0]
        raise SweepError(
            f"{path}: {len(foreign)} recorded runs are not runs of this sweep (the first, {run_id}, on line "
            f"{i + 2}): the sweep file changed since they were recorded; run it with another --out, or "
            "restore the sweep file"
        )
    for i, row in enumerate(rows):
        settings = expected[row["run_id"]]
        for col, want in settings.items():
            if row.get(col, want) != want:
                raise SweepError(
                    f"{path}, line {i + 2}: column {col!r} is {clean_field(row[col], 80)!r}, but run "
                    f"{row['run_id']} has {clean_field(want, 80)!r} (an edited row?); repair or delete that line"
                )
        for col in METRIC_COLUMNS:
            text = row[col]
            needed = row["status"] == "ok" and col != "diverged_at_s"
            if (text or needed) and not _is_number(text):
                raise SweepError(
                    f"{path}, line {i + 2}: metric {col!r} is {clean_field(text, 80)!r}, not a number; "
                    "repair or delete that line"
                )


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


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
