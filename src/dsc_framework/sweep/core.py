"""The driver: :func:`run_sweep` submits the runs not yet recorded, records
each as it finishes and handles Ctrl-C (stop submitting, then abandon)."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..fileio import atomic_path
from .errors import SweepError
from .executors import make_executor
from .report import SweepReport
from .results import COLUMNS, ResultsWriter, clean_field, csv_line, fsync_dir, recover
from .runner import execute_run
from .runs import RunSpec, Sweep

__all__ = ["run_sweep"]


@contextmanager
def _interrupt_flag() -> Iterator[threading.Event]:
    """First Ctrl-C sets the event (stop submitting), a second one raises
    KeyboardInterrupt. Only in the main thread; elsewhere the event is never set."""
    flag = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(signum: int, frame: Any) -> None:
        if flag.is_set():
            raise KeyboardInterrupt
        flag.set()

    old = signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, old)


def run_sweep(
    sweep: Sweep,
    out: str | os.PathLike[str],
    *,
    resume: bool = False,
    executor: str | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[SweepReport], None] | None = None,
) -> SweepReport:
    """Run the sweep's runs not yet recorded in ``out``/``sweep.results``.

    Args:
        sweep: from :func:`load_sweep`.
        out: output folder (created).
        resume: continue an existing results file (else it must not exist).
        executor, workers, scheduler: override the sweep file's.
        progress: called with the report after every finished run.

    Returns the session's :class:`SweepReport` (``interrupted`` after Ctrl-C).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / sweep.results
    report = SweepReport(total=len(sweep.runs), results=path)
    if path.exists():
        if not resume:
            raise SweepError(f"{path} exists: continue that sweep with --resume, or choose another --out")
        rows, report.dropped = recover(path)
    else:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            tmp.write_text(csv_line(COLUMNS), encoding="utf-8")
        fsync_dir(path.parent)
        rows = []
    ours = set(sweep.run_ids())
    recorded = {r["run_id"] for r in rows}
    report.foreign = len(recorded - ours)
    report.recorded_before = len(recorded & ours)
    todo = [r for r in sweep.runs if r.run_id not in recorded]
    name = executor or sweep.executor
    n_workers = sweep.workers if workers is None else workers
    if isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 0:
        raise ConfigError(f"workers must be an integer >= 0 (0 = every core), got {n_workers!r}")
    address = sweep.scheduler if scheduler is None else scheduler
    if not todo:
        report.executor = name
        return report
    start = time.perf_counter()  # the session's time includes starting the workers
    ex = make_executor(name, n_workers, address if name == "dask" else "")
    report.executor = ex.describe()
    writer = ResultsWriter(path)
    pending: dict[Any, RunSpec] = {}
    infra_error: str | None = None
    window = 2 * ex.workers + 2
    queue = iter(todo)
    exhausted = False
    if progress is not None:
        progress(report)
    try:
        with _interrupt_flag() as stop:
            try:
                while True:
                    while not (stop.is_set() or infra_error or exhausted) and len(pending) < window:
                        spec = next(queue, None)
                        if spec is None:
                            exhausted = True
                            break
                        pending[ex.submit(execute_run, sweep.base, spec)] = spec
                    if (stop.is_set() or infra_error) and pending:
                        for fut in ex.cancel(list(pending)):
                            pending.pop(fut, None)
                    if not pending:
                        break
                    for fut in ex.wait(list(pending), 0.25):
                        spec = pending.pop(fut)
                        try:
                            result = fut.result()
                        except Exception as e:  # the executor's failure, not the run's: not recorded
                            infra_error = infra_error or f"{type(e).__name__}: {e}"
                            continue
                        row = {**spec.settings_row(), **result}
                        writer.append(row)
                        report.done += 1
                        if row["status"] == "ok":
                            report.ok += 1
                        else:
                            report.failed += 1
                        report.elapsed = time.perf_counter() - start
                        if progress is not None:
                            progress(report)
            except KeyboardInterrupt:
                report.abandoned = len(pending)
                ex.abort()
                ex = None
                stop.set()
            report.interrupted = stop.is_set()
    finally:
        writer.close()
        if ex is not None:
            ex.close()
        report.elapsed = time.perf_counter() - start
    if infra_error and not report.interrupted:
        raise SweepError(
            f"the {report.executor} executor failed ({clean_field(infra_error, 300)}); {report.done} runs "
            f"of this session are recorded in {path}; continue with --resume"
        )
    return report
