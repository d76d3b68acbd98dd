"""Safe file output.

Atomic writes: write to a temporary file in the target's folder, then rename
over the target, so a crash never leaves a half-written file and a reader
sees either the old or the new content. Output folders: checks that name the
bad ``--out`` / page path, a manifest of the files dsc-sim wrote in a folder
(:class:`OutputFiles`: nothing else is replaced without force), and an
exclusive lock for the processes that write one folder (:func:`folder_lock`)."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import InputError

__all__ = [
    "LOCK_OWNER",
    "MANIFEST",
    "OutputFiles",
    "atomic_path",
    "atomic_write_text",
    "check_folder",
    "check_page",
    "folder_lock",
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


def check_folder(path: str | os.PathLike[str], option: str = "--out", given: str | None = None) -> Path:
    """``path`` as an output folder: it may not exist yet, but must not be (or
    lie under) a file and must be writable. :class:`InputError` otherwise,
    naming ``option`` and ``given`` (what the user gave; default ``path``)."""
    path = Path(path)
    shown = repr(given if given is not None else str(path))
    if path.exists() and not path.is_dir():
        raise InputError(
            f"{option} {str(path)!r} is a file, not a folder", key=option, value=given or str(path), valid="a folder"
        )
    probe = path
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(
            f"{option} {shown} lies under {str(probe)!r}, which is a file, not a folder",
            key=option,
            value=given or str(path),
            valid="a folder",
        )
    if not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(
            f"{option} {shown} cannot be written: {str(probe)!r} is not writable",
            key=option,
            value=given or str(path),
            valid="a writable folder",
        )
    return path


def check_page(path: str | os.PathLike[str], option: str) -> Path:
    """``path`` as an HTML page to write: its name ends in ``.html`` and its
    folder can be written. :class:`InputError` otherwise."""
    path = Path(path)
    if path.is_dir():
        raise InputError(
            f"{option} {str(path)!r} is a folder; give a file name ending in .html",
            key=option,
            value=str(path),
            valid="a file name ending in .html",
        )
    if path.suffix.lower() != ".html":
        raise InputError(
            f"{option} {str(path)!r} does not end in .html (a page name must, so that no run or data file "
            "is replaced by a page)",
            key=option,
            value=str(path),
            valid="a file name ending in .html",
        )
    check_folder(path.parent, option, given=str(path))
    return path


def _stamp(path: Path) -> list[int]:
    st = path.stat()
    return [st.st_size, st.st_mtime_ns]


def _manifest(folder: Path) -> dict[str, list[int]]:
    try:
        doc = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    files = doc.get("files") if isinstance(doc, dict) else None
    return {k: v for k, v in files.items() if isinstance(v, list)} if isinstance(files, dict) else {}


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
            entries = _manifest(folder)
            entries.update({p.name: _stamp(p) for p in files if p.is_file()})
            atomic_write_text(folder / MANIFEST, json.dumps({"files": entries}, indent=1, sort_keys=True) + "\n")


# ---------------------------------------------------------------- folder locks
#: While a process holds a folder's lock, this file in the folder names its process id.
LOCK_OWNER = ".dsc-sim.lock"
_HELD: dict[Path, list[int]] = {}  # folder -> [descriptor, depth]: re-entrant within a process


@contextmanager
def folder_lock(folder: str | os.PathLike[str], what: str = "dsc-sim") -> Iterator[None]:
    """Hold an exclusive lock on ``folder`` for the block (``fcntl.flock`` on
    the folder itself, so no lock file is left behind; re-entrant within a
    process); :data:`LOCK_OWNER` names the holder's process id meanwhile. If
    another process holds it, :class:`InputError` names that process's id.
    Without ``fcntl`` (not a POSIX system) no lock is taken."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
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
            pid = (key / LOCK_OWNER).read_text(encoding="utf-8").strip()
        except OSError:  # it is just ending
            pid = "?"
        raise InputError(
            f"another {what} (pid {pid}) is writing {str(folder)!r}; wait for it to end, or choose another --out",
            key="--out",
            value=str(folder),
            valid="a folder no other dsc-sim process is writing",
        ) from None
    owner = key / LOCK_OWNER
    try:
        owner.write_text(f"{os.getpid()}\n", encoding="utf-8")
        _HELD[key] = [fd, 1]
        yield
    finally:
        _HELD.pop(key, None)
        owner.unlink(missing_ok=True)
        os.close(fd)  # releases the lock
