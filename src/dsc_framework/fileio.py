"""Safe file output.

Atomic writes: write to a temporary file in the target's folder, then rename
over the target, so a crash never leaves a half-written file and a reader
sees either the old or the new content. Output folders: a manifest of the
files dsc-sim wrote in a folder (:class:`OutputFiles`: nothing else is
replaced without force), the set of files one run writes (:class:`RunSet`:
replaced as a whole, marked "in progress" until it is complete), and an
exclusive lock for the processes that write one folder (:func:`folder_lock`).
The command-line checks of output paths are in :mod:`dsc_framework.cli_checks`."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from .errors import InputError

__all__ = [
    "COMPLETE",
    "IN_PROGRESS",
    "LOCK_OWNER",
    "MANIFEST",
    "OutputFiles",
    "RunSet",
    "atomic_path",
    "atomic_write_text",
    "folder_lock",
    "remove_temp_files",
    "run_state",
]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path``
    (with the usual permissions, 0o666 less the umask), on error it is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as err:
        if err.filename is None:  # a write's failure (disk full ...) names no file: name the one being written
            raise OSError(err.errno, err.strerror or str(err), str(path)) from err
        raise
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


# ---------------------------------------------------------------- output folders
#: The manifest dsc-sim keeps in each folder it writes to: the files it wrote
#: there, with their size and modification time (our choice: a file changed
#: since, or one not listed, is the user's and is not replaced without force).
MANIFEST = ".dsc-sim-files.json"


def _stamp(path: Path) -> list[int]:
    st = path.stat()
    return [st.st_size, st.st_mtime_ns]


def _read_manifest(folder: Path) -> dict[str, Any]:
    """The folder's manifest: ``{"files": {name: [size, mtime_ns]}, "run": {...}}`` (``run`` only when
    a :class:`RunSet` wrote it); an empty one when missing or unreadable."""
    try:
        doc = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        doc = {}
    doc = doc if isinstance(doc, dict) else {}
    files = doc.get("files")
    doc["files"] = {k: v for k, v in files.items() if isinstance(v, list)} if isinstance(files, dict) else {}
    if not isinstance(doc.get("run"), dict):
        doc.pop("run", None)
    return doc


def _write_manifest(folder: Path, doc: dict[str, Any]) -> None:
    atomic_write_text(folder / MANIFEST, json.dumps(doc, indent=1, sort_keys=True) + "\n")


def _manifest(folder: Path) -> dict[str, list[int]]:
    files: dict[str, list[int]] = _read_manifest(folder)["files"]
    return files


class OutputFiles:
    """The files one command writes, guarded: :meth:`claim` them before any
    work, :meth:`record` them once written.

    A file that exists and is not listed, unchanged, in its folder's
    :data:`MANIFEST` is the user's: claiming it raises :class:`InputError`,
    or with ``force`` reports one line through ``warn`` and goes on.
    """

    def __init__(self, *, force: bool = False, warn: Callable[[str], None] | None = None) -> None:
        self.force = force
        self.warn = warn
        self.claimed: list[Path] = []

    def is_ours(self, path: Path) -> bool:
        """Whether ``path`` is a file dsc-sim wrote and nobody changed since."""
        stamp = _manifest(path.parent).get(path.name)
        return stamp is not None and path.is_file() and _stamp(path) == stamp

    def claim(self, *paths: str | os.PathLike[str], option: str = "--out") -> None:
        """Check that each path may be written (see the class)."""
        for p in map(Path, paths):
            if p.name == MANIFEST:
                raise InputError(f"{str(p)!r} is dsc-sim's own manifest", key=option, value=str(p))
            if p.is_dir():
                raise InputError(f"{str(p)!r} is a folder; dsc-sim would write a file there", key=option, value=str(p))
            if p.exists() and not self.is_ours(p):
                if not self.force:
                    raise InputError(
                        f"{str(p)!r} exists and was not written by dsc-sim; use --force to replace it, "
                        f"or choose another {option}",
                        key=option,
                        value=str(p),
                        valid="a path dsc-sim wrote before, or a new one",
                    )
                if self.warn is not None:
                    self.warn(f"replacing {str(p)!r}, which dsc-sim did not write (--force)")
            self.claimed.append(p)

    def record(self, *paths: str | os.PathLike[str]) -> None:
        """List the written files in their folders' manifests (atomically)."""
        by_folder: dict[Path, list[Path]] = {}
        for p in map(Path, paths):
            by_folder.setdefault(p.parent, []).append(p)
        for folder, files in by_folder.items():
            doc = _read_manifest(folder)
            doc["files"].update({p.name: _stamp(p) for p in files if p.is_file()})
            run = doc.get("run")
            if run is not None and run.get("state") == IN_PROGRESS and run.get("pid") == os.getpid():
                run["files"] = sorted({*run.get("files", []), *(p.name for p in files)})
            _write_manifest(folder, doc)


# ---------------------------------------------------------------- run sets
#: A run set's states in the manifest: written first, and once every file is written.
IN_PROGRESS, COMPLETE = "in progress", "complete"


def run_state(folder: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The manifest's record of the last run set written in ``folder``
    (``{"state", "command", "pid", "files"}``), or None."""
    run: dict[str, Any] | None = _read_manifest(Path(folder)).get("run")
    return run


def remove_temp_files(folder: str | os.PathLike[str], names: list[str]) -> None:
    """Remove the temporary files a killed process left beside ``names`` in
    ``folder`` (call it with the folder's lock held: no other writer then)."""
    for tmp in _temp_files(Path(folder), set(names)):
        tmp.unlink(missing_ok=True)


def _temp_files(folder: Path, names: set[str]) -> list[Path]:
    """Temporary files :func:`atomic_path` left beside ``names`` (a process
    killed mid-write): ``.NAME.`` then mkstemp's 8 random characters and a suffix."""
    out = []
    for entry in folder.iterdir() if folder.is_dir() else ():
        if entry.name.startswith(".") and entry.is_file():
            for name in names:
                prefix = f".{name}."
                if entry.name.startswith(prefix) and len(entry.name) >= len(prefix) + 8:
                    out.append(entry)
                    break
    return out


class RunSet:
    """The files one run writes into ``folder``, replaced as a whole (our
    choice: a folder holds one run's files, never a mix of two runs').

    :meth:`begin` (with the folder's lock held) marks the manifest's run
    record "in progress", removes the files of the previous run set that
    dsc-sim wrote and nobody changed since, and the temporary files a killed
    process left beside the new names; :class:`OutputFiles.record` then lists
    each file in the run set as it is written, and :meth:`finish` marks it
    "complete". A run that stops early (an error, Ctrl-C, SIGTERM, a crash)
    leaves its record "in progress": its files are never taken for a whole run.

    ``legacy(name, listed)`` tells the files of a run written before run
    records existed (a manifest without one, listing ``listed``): the
    previous set is those of them it lists.
    """

    def __init__(self, folder: str | os.PathLike[str], command: str, legacy: Callable[[str, set[str]], bool]) -> None:
        self.folder = Path(folder)
        self.command = command
        self.legacy = legacy

    def begin(self, names: list[str]) -> list[str]:
        """Start the run set that will write ``names``; returns the names of
        the previous set's files it removed."""
        doc = _read_manifest(self.folder)
        files: dict[str, list[int]] = doc["files"]
        listed = set(files)
        previous = doc["run"].get("files") if "run" in doc else [n for n in files if self.legacy(n, listed)]
        doc["run"] = {"state": IN_PROGRESS, "command": self.command, "pid": os.getpid(), "files": []}
        _write_manifest(self.folder, doc)  # first: from here on, the folder's run is incomplete
        removed = []
        for name in previous or []:
            path = self.folder / name
            if not isinstance(name, str) or name == MANIFEST or path.parent != self.folder:
                continue
            if name in files and path.is_file() and _stamp(path) == files[name]:
                path.unlink()
                removed.append(name)
            files.pop(name, None)
        for tmp in _temp_files(self.folder, set(names)):
            tmp.unlink(missing_ok=True)
        _write_manifest(self.folder, doc)
        return removed

    def finish(self) -> None:
        """Mark the run set complete."""
        doc = _read_manifest(self.folder)
        run = doc.get("run")
        if run is not None and run.get("pid") == os.getpid():
            run["state"] = COMPLETE
            _write_manifest(self.folder, doc)


# ---------------------------------------------------------------- folder locks
#: While a process holds a folder's lock, this file in the folder names its process id.
LOCK_OWNER = ".dsc-sim.lock"
_HELD: dict[Path, list[int]] = {}  # folder -> [descriptor, depth]: re-entrant within a process


@contextmanager
def folder_lock(folder: str | os.PathLike[str], what: str = "dsc-sim") -> Iterator[None]:
    """Hold an exclusive lock on ``folder`` for the block (``fcntl.flock`` on
    the folder itself, so no lock file is left behind; re-entrant within a
    process); :data:`LOCK_OWNER` names the holder's process id and ``what``
    it is (e.g. "dsc-sim run") meanwhile. If another process holds it,
    :class:`InputError` names that process's id and command.
    Without ``fcntl`` (not a POSIX system) no lock is taken."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(
            f"cannot create the output folder {str(folder)!r}: {err.strerror or err}",
            key="--out",
            value=str(folder),
            valid="a folder that can be created and written",
        ) from None
    key = folder.resolve()
    if key in _HELD:
        _HELD[key][1] += 1
        try:
            yield
        finally:
            _HELD[key][1] -= 1
        return
    fd = os.open(key, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        try:
            pid, _, holder = (key / LOCK_OWNER).read_text(encoding="utf-8").strip().partition(" ")
        except OSError:  # it is just ending
            pid, holder = "?", ""
        raise InputError(
            f"another {holder or what} (pid {pid}) is writing {str(folder)!r}; wait for it to end, "
            "or choose another --out",
            key="--out",
            value=str(folder),
            valid="a folder no other dsc-sim process is writing",
        ) from None
    owner = key / LOCK_OWNER
    try:
        owner.write_text(f"{os.getpid()} {what}\n", encoding="utf-8")
        _HELD[key] = [fd, 1]
        yield
    finally:
        _HELD.pop(key, None)
        owner.unlink(missing_ok=True)
        os.close(fd)  # releases the lock
