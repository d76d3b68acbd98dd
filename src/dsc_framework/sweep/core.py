"""The driver: :func:`run_sweep` locks the output folder, checks what is
recorded, submits the runs not yet recorded, records each as it finishes and
handles Ctrl-C (stop submitting, then abandon)."""

from __future__ import annotations

import json
import os
import pickle
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ..fileio import atomic_path, folder_lock
from .errors import SweepError
from .executors import check_scheduler, check_workers, make_executor
from .report import SweepReport
from .results import COLUMNS, ResultsWriter, check_rows, clean_field, csv_line, fsync_dir, recover
from .runner import execute_runs
from .runs import RunSpec, Sweep, canonical_json, first_difference, identity_file
from .summary import check_results_name

__all__ = ["run_sweep"]


class _Interrupts:
    """Ctrl-C while a sweep runs: the first sets :attr:`stop` (stop
    submitting), a second raises KeyboardInterrupt (abandon the running runs),
    later ones - while the session winds up - are ignored, so that the report
    (and its resume hint) is never lost."""

    def __init__(self) -> None:
        self.stop = threading.Event()
        self.closing = False

    def __call__(self, signum: int, frame: Any) -> None:
        if self.closing:
            return
        if self.stop.is_set():
            self.closing = True
            raise KeyboardInterrupt
        self.stop.set()


@contextmanager
def _interrupts() -> Iterator[_Interrupts]:
    """Install :class:`_Interrupts` as the SIGINT handler for the block (in the
    main thread only; elsewhere it is never triggered)."""
    flag = _Interrupts()
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    old = signal.signal(signal.SIGINT, flag)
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
        out: output folder (created). It is locked for the session
            (:func:`~dsc_framework.fileio.folder_lock`): a second sweep on it
            fails at once, naming this one's process id.
        resume: continue an existing results file (else it must not exist,
            or hold no run).
        executor, workers, scheduler: override the sweep file's.
        progress: called with the report after every finished run.

    Returns the session's :class:`SweepReport` (``interrupted`` after Ctrl-C).

    Raises:
        SweepError: the results file is not this sweep's (another sweep's runs,
            an edited row, a corrupt line) or the executor failed.
        InputError: ``out`` cannot be written, or another sweep writes it.
    """
    out = Path(out)
    check_results_name(sweep.results)
    name = executor or sweep.executor
    n_workers = check_workers(sweep.workers if workers is None else workers)
    address = check_scheduler(sweep.scheduler if scheduler is None else scheduler)
    with folder_lock(out, "dsc-sim sweep"):
        return _session(sweep, out, resume, name, n_workers, address, progress)


def _session(
    sweep: Sweep,
    out: Path,
    resume: bool,
    name: str,
    n_workers: int,
    address: str,
    progress: Callable[[SweepReport], None] | None,
) -> SweepReport:
    path = out / sweep.results
    report = SweepReport(total=len(sweep.runs), results=path)
    rows: list[dict[str, str]] = []
    if path.exists():
        if not resume and path.read_bytes().count(b"\n") > 1:  # more than a header: refused before any change
            raise SweepError(f"{path} exists: continue that sweep with --resume, or choose another --out")
        rows, report.dropped = recover(path)
        if rows:
            _check_identity(sweep, out, path)
        check_rows(rows, {r.run_id: r.settings_row() for r in sweep.runs}, path)
        _write_identity(sweep, out)
    recorded = {r["run_id"] for r in rows}
    report.recorded_before = len(recorded)
    todo = [r for r in sweep.runs if r.run_id not in recorded]
    report.executor = name
    if not todo:
        return report
    start = time.perf_counter()  # the session's time includes starting the workers
    with _interrupts() as flag:
        ex = make_executor(name, n_workers, address if name == "dask" else "")
        try:
            if not path.exists():  # only now: an executor that fails to start leaves no file behind
                _write_identity(sweep, out)
                with atomic_path(path) as tmp:
                    tmp.write_text(csv_line(COLUMNS), encoding="utf-8")
                fsync_dir(path.parent)
            writer = ResultsWriter(path)
        except BaseException:
            ex.close()
            raise
        report.executor = ex.describe()
        if progress is not None:
            progress(report)
        try:
            infra_error, ex = _drive(sweep, todo, ex, writer, flag, report, start, progress)
        finally:
            flag.closing = True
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


def _check_identity(sweep: Sweep, out: Path, path: Path) -> None:
    """:class:`SweepError` naming the first setting (a controller's class, a
    base scenario's setting) that changed since the recorded runs were run."""
    try:
        recorded = json.loads((out / identity_file(sweep.results)).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return  # recorded before identities were kept: the run ids alone decide
    diff = first_difference(recorded, sweep.identity)
    if diff is not None:
        raise SweepError(
            f"{path}: the sweep changed since its runs were recorded ({diff}); its recorded runs are not runs "
            "of this sweep: run it with another --out, or restore the sweep file"
        )


def _write_identity(sweep: Sweep, out: Path) -> None:
    with atomic_path(out / identity_file(sweep.results)) as tmp:
        tmp.write_text(canonical_json(sweep.identity) + "\n", encoding="utf-8")


def batch_size(runs: int, workers: int) -> int:
    """Runs per worker call: enough to make the round trip to a worker cheap
    beside the runs, few enough that every worker stays busy to the end and a
    Ctrl-C waits for little (our choice: at most 4, and at least 8 calls per worker)."""
    return max(1, min(4, runs // (8 * max(workers, 1))))


def _shipped(sweep: Sweep) -> bytes | None:
    """The sweep's prepared base, pickled once for every batch (None: the
    workers prepare it; also when something in it cannot be pickled)."""
    if sweep.prepared is None:
        return None
    try:
        return pickle.dumps(sweep.prepared, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:  # e.g. a user's object that does not pickle: each worker prepares the base
        return None


def _drive(
    sweep: Sweep,
    todo: list[RunSpec],
    ex: Any,
    writer: ResultsWriter,
    flag: _Interrupts,
    report: SweepReport,
    start: float,
    progress: Callable[[SweepReport], None] | None,
) -> tuple[str | None, Any]:
    """Submit batches of runs (:func:`batch_size`; a window of ``2 workers + 2``
    batches at a time) and record each run until done, Ctrl-C or an executor
    failure. Returns the failure's text (or None) and the executor (None once
    aborted by a second Ctrl-C)."""
    pending: dict[Any, list[RunSpec]] = {}
    infra_error: str | None = None
    shipped = _shipped(sweep)
    window = 2 * ex.workers + 2
    size = batch_size(len(todo), ex.workers)
    batches = iter([todo[i : i + size] for i in range(0, len(todo), size)])
    exhausted = False
    try:
        while True:
            while not (flag.stop.is_set() or infra_error or exhausted) and len(pending) < window:
                batch = next(batches, None)
                if batch is None:
                    exhausted = True
                    break
                pending[ex.submit(execute_runs, sweep.base, batch, shipped)] = batch
            if (flag.stop.is_set() or infra_error) and pending:
                for fut in ex.cancel(list(pending)):
                    pending.pop(fut, None)
            if not pending:
                break
            for fut in ex.wait(list(pending), 0.25):
                batch = pending.pop(fut)
                try:
                    results = fut.result()
                except Exception as e:  # the executor's failure, not the run's: not recorded
                    infra_error = infra_error or f"{type(e).__name__}: {e}"
                    continue
                for spec, result in zip(batch, results, strict=True):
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
        flag.closing = True
        report.abandoned = sum(len(b) for b in pending.values())
        ex.abort()
        ex = None
    report.interrupted = flag.stop.is_set()
    return infra_error, ex
