"""Executors by name (a plain registry, :data:`EXECUTORS`): a local process
pool whose workers end when the parent dies, dask distributed, and
``inline`` (the runs one after the other in this process: no start-up, for
small sweeps, debugging and tests)."""

from __future__ import annotations

import importlib.util
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor
from concurrent.futures import wait as _futures_wait
from typing import Any
from urllib.parse import urlsplit

from ..errors import ConfigError
from ..names import shown
from .errors import SweepError
from .reader import Reader

__all__ = [
    "EXECUTORS",
    "MAX_WORKERS",
    "DaskExecutor",
    "InlineExecutor",
    "LocalExecutor",
    "check_executor",
    "check_scheduler",
    "check_workers",
    "make_executor",
]


def _install_hint(name: str) -> str:
    if name == "dask":
        return "install it with: pip install 'dsc_framework[sweep]' (or: pip install 'dask[distributed]')"
    return ""


def _executor_available(name: str) -> str | None:
    """None if the executor can run here, else the reason (with how to install)."""
    if name == "dask" and importlib.util.find_spec("distributed") is None:
        return f"the 'dask' executor needs dask.distributed, which is not installed; {_install_hint('dask')}"
    return None


def check_executor(name: Any, reader: Reader | None) -> str:
    def fail(msg: str) -> ConfigError:
        return reader.fail(msg, "executor", "sweep") if reader else ConfigError(msg)

    if not isinstance(name, str) or name not in EXECUTORS:
        raise fail(
            f"unknown executor {name!r}; available executors: {list(EXECUTORS)} (for 'dask', {_install_hint('dask')})"
        )
    missing = _executor_available(name)
    if missing:
        raise fail(missing)
    return name


#: Most worker processes a sweep starts (our choice: each holds a Python
#: interpreter, Pinocchio and a prepared scenario, about 150-300 MB).
MAX_WORKERS = 256
#: The address schemes of a dask scheduler.
SCHEDULER_SCHEMES = ("tcp", "tls", "ucx", "inproc", "ws", "wss")


def check_workers(workers: Any, fail: Any = ConfigError) -> int:
    """``workers`` as an integer in 0 .. :data:`MAX_WORKERS` (0 = every core)."""
    valid = f"an integer >= 0 and <= {MAX_WORKERS} (0 = every core)"
    if isinstance(workers, bool) or not isinstance(workers, int) or not 0 <= workers <= MAX_WORKERS:
        raise fail(f"workers must be {valid}, got {shown(workers)}")
    return workers


def check_scheduler(address: Any, fail: Any = ConfigError) -> str:
    """A dask scheduler's address (``tcp://HOST:PORT``, or another of dask's
    :data:`SCHEDULER_SCHEMES`), or "" (none: a LocalCluster)."""
    if address == "":
        return ""
    valid = "tcp://HOST:PORT (or tls://, ucx://, inproc://, ws://, wss://)"
    try:
        parts = urlsplit(address) if isinstance(address, str) else None
        port_ok = parts is not None and (parts.scheme == "inproc" or parts.port is not None)
    except ValueError:
        parts, port_ok = None, False
    if parts is None or parts.scheme not in SCHEDULER_SCHEMES or not parts.netloc or not port_ok:
        raise fail(f"scheduler {shown(address)} is not a dask scheduler address: give {valid}")
    return str(address)


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _worker_init() -> None:
    """Workers ignore Ctrl-C (the parent decides: it records what finishes) and
    end when the parent dies (a killed sweep leaves no process behind): on Linux
    the kernel sends SIGTERM (PR_SET_PDEATHSIG); elsewhere a watchdog thread
    notices the new parent id."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)

    def watchdog() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watchdog, name="sweep-parent-watchdog", daemon=True).start()


def _check_main_script(executor: str) -> None:
    """:class:`ConfigError` when "spawn" worker processes could not start: each one
    first runs the main script again (as ``__mp_main__``; ``multiprocessing``'s
    spawn, also under dask's LocalCluster), and a script read from standard input
    (``python - < run.py``: its ``__file__`` is ``"<stdin>"``) is no file; the pool
    would break at its first run with a bare BrokenProcessPool (local) or a nanny
    that fails to start (dask). The path is the one the workers use (relative to
    the directory the process started in); a frozen application does not run its
    main script again."""
    import multiprocessing.process

    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if main is None or getattr(main, "__spec__", None) is not None or not isinstance(path, str):
        return  # python -m, python -c, an interactive session: no script is run again
    if getattr(sys, "frozen", False):
        return
    start = getattr(multiprocessing.process, "ORIGINAL_DIR", None)  # set when the module is imported
    where = path if os.path.isabs(path) or start is None else os.path.join(start, path)
    if not os.path.isfile(where):
        raise ConfigError(
            f"the {executor!r} executor's worker processes start by running the main script {path!r} again, "
            "and it is not a file (a script read from standard input?): save the script to a file and "
            "run that, or use executor = 'inline' (the runs in this process)"
        )


class LocalExecutor:
    """Processes on this machine (``concurrent.futures.ProcessPoolExecutor``,
    "spawn" start method: our choice, the same on every platform)."""

    def __init__(self, workers: int = 0, scheduler: str = "") -> None:
        if scheduler:
            raise ConfigError("a scheduler address applies to the 'dask' executor only")
        import multiprocessing

        _check_main_script("local")
        self.workers = workers or _cores()
        self._pool = ProcessPoolExecutor(
            self.workers, mp_context=multiprocessing.get_context("spawn"), initializer=_worker_init
        )

    def describe(self) -> str:
        return f"local x{self.workers}"

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self._pool.submit(fn, *args)

    def wait(self, futures: list[Any], timeout: float) -> list[Any]:
        done, _ = _futures_wait(futures, timeout=timeout, return_when=FIRST_COMPLETED)
        return list(done)

    def cancel(self, futures: list[Any]) -> list[Any]:
        """Cancel what has not started; returns the cancelled futures."""
        return [f for f in futures if f.cancel()]

    def abort(self) -> None:
        """Stop now: terminate the worker processes."""
        for p in list(getattr(self._pool, "_processes", {}).values()):
            p.terminate()
        self._pool.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class InlineExecutor:
    """The runs one at a time in this process, each when it is waited for (a
    run is not interrupted: Ctrl-C takes effect between runs)."""

    def __init__(self, workers: int = 0, scheduler: str = "") -> None:
        if scheduler:
            raise ConfigError("a scheduler address applies to the 'dask' executor only")
        self.workers = 1
        self._queue: list[tuple[Future[Any], Callable[..., Any], tuple[Any, ...]]] = []

    def describe(self) -> str:
        return "inline"

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future[Any]:
        fut: Future[Any] = Future()
        self._queue.append((fut, fn, args))
        return fut

    def wait(self, futures: list[Any], timeout: float) -> list[Any]:
        """Run the oldest submitted run among ``futures`` (``timeout`` does not apply)."""
        done = [f for f in futures if f.done()]
        if done:
            return done
        for k, (fut, fn, args) in enumerate(self._queue):
            if fut in futures and fut.set_running_or_notify_cancel():
                del self._queue[k]
                try:
                    fut.set_result(fn(*args))
                except Exception as e:  # delivered through the future, as a pool would
                    fut.set_exception(e)
                return [fut]
        return []

    def cancel(self, futures: list[Any]) -> list[Any]:
        """Cancel every run not started (here: all not finished)."""
        cancelled = [f for f in futures if f.cancel()]
        self._queue = [q for q in self._queue if not q[0].cancelled()]
        return cancelled

    def abort(self) -> None:
        self.close()

    def close(self) -> None:
        for fut, _, _ in self._queue:
            fut.cancel()
        self._queue.clear()


class DaskExecutor:
    """Dask distributed: a ``LocalCluster`` of ``workers`` single-threaded
    worker processes, or the cluster of an existing scheduler."""

    def __init__(self, workers: int = 0, scheduler: str = "") -> None:
        missing = _executor_available("dask")
        if missing:
            raise ConfigError(missing)
        import logging

        import dask
        from distributed import Client, LocalCluster

        self._cluster = None
        if scheduler:
            try:
                self._client = Client(scheduler, timeout=30)
            except (OSError, TimeoutError, ValueError, TypeError) as e:
                raise SweepError(f"cannot reach the dask scheduler {shown(scheduler)}: {shown(str(e), 200)}") from None
            self.workers = max(len(self._client.scheduler_info().get("workers", {})), 1)
            self._where = scheduler
        else:
            _check_main_script("dask")
            self.workers = workers or _cores()
            # Our choice: no statistical profiler in the workers; it samples the
            # running thread every 10 ms, which cost ~9 % CPU per run here.
            with dask.config.set({"distributed.worker.profile.enabled": False}):
                self._cluster = LocalCluster(
                    n_workers=self.workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
            self._client = Client(self._cluster)
            self._where = "LocalCluster"

    def describe(self) -> str:
        return f"dask {self._where} x{self.workers}"

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        return self._client.submit(fn, *args, pure=False)

    def wait(self, futures: list[Any], timeout: float) -> list[Any]:
        from distributed import wait

        try:
            done, _ = wait(futures, timeout=timeout, return_when="FIRST_COMPLETED")
        except TimeoutError:
            return []
        return list(done)

    def cancel(self, futures: list[Any]) -> list[Any]:
        """Cancel all but the oldest ``workers`` unfinished futures (dask does not
        tell the client which ones run; they are scheduled in submission order)."""
        pending = [f for f in futures if not f.done()][self.workers :]
        if pending:
            self._client.cancel(pending)
        return pending

    def abort(self) -> None:
        self.close()

    def close(self) -> None:
        try:
            self._client.close()
        finally:
            if self._cluster is not None:
                self._cluster.close()


#: Executors by name (a plain registry).
EXECUTORS: dict[str, Callable[[int, str], Any]] = {
    "local": LocalExecutor,
    "dask": DaskExecutor,
    "inline": InlineExecutor,
}


def make_executor(name: str, workers: int = 0, scheduler: str = "") -> Any:
    """An executor by registry name; :class:`ConfigError` lists the available
    ones (and how to install dask when it is missing)."""
    check_executor(name, None)
    return EXECUTORS[name](workers, scheduler)
