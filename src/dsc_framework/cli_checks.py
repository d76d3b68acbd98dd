"""The command line's checks of its options: output folders and pages, and
the numbers and addresses ``dsc-sim`` takes, each refused in one line naming
the option (:class:`~dsc_framework.errors.InputError`)."""

from __future__ import annotations

import os
from pathlib import Path
from urllib.parse import urlsplit

from .errors import InputError
from .names import shown

__all__ = ["check_count", "check_folder", "check_page", "check_seed", "check_zmq_url"]


def check_folder(path: str | os.PathLike[str], option: str = "--out", given: str | None = None) -> Path:
    """``path`` as an output folder: it may not exist yet, but must not be (or
    lie under) a file and must be writable. :class:`InputError` otherwise,
    naming ``option`` and ``given`` (what the user gave; default ``path``)."""
    if "\0" in os.fspath(path):
        raise InputError(
            f"{option} {shown(os.fspath(path))} holds a NUL character, which no file name can",
            key=option,
            value=os.fspath(path),
            valid="a path without NUL characters",
        )
    path = Path(path)
    where = repr(given if given is not None else str(path))
    if path.exists() and not path.is_dir():
        raise InputError(
            f"{option} {str(path)!r} is a file, not a folder", key=option, value=given or str(path), valid="a folder"
        )
    probe = path
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(
            f"{option} {where} lies under {str(probe)!r}, which is a file, not a folder",
            key=option,
            value=given or str(path),
            valid="a folder",
        )
    if not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(
            f"{option} {where} cannot be written: {str(probe)!r} is not writable",
            key=option,
            value=given or str(path),
            valid="a writable folder",
        )
    return path


def check_page(path: str | os.PathLike[str], option: str) -> Path:
    """``path`` as an HTML page to write: its name ends in ``.html`` and its
    folder can be written. :class:`InputError` otherwise."""
    if "\0" in os.fspath(path):
        check_folder(path, option)  # refuses it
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


def check_count(value: int, option: str, low: int = 1, high: int | None = None) -> int:
    """An integer option in ``low .. high``; :class:`InputError` naming ``option`` otherwise."""
    valid = f"an integer >= {low}" + (f" and <= {high}" if high is not None else "")
    if value < low or (high is not None and value > high):
        raise InputError(f"{option} must be {valid}, got {value}", key=option, value=value, valid=valid)
    return value


def check_seed(value: int, option: str = "--seed") -> int:
    """A random seed: an integer in 0 .. 2**32 - 1 (what numpy's generators take)."""
    return check_count(value, option, low=0, high=2**32 - 1)


def check_zmq_url(url: str, option: str = "--zmq-url") -> str:
    """A meshcat server's ZeroMQ address: ``tcp://HOST:PORT`` (PORT 1 .. 65535)."""
    valid = "tcp://HOST:PORT, e.g. tcp://127.0.0.1:6000"
    try:
        parts = urlsplit(url)
        port = parts.port
    except ValueError:
        port = None
        parts = None
    if parts is None or parts.scheme != "tcp" or not parts.hostname or port is None or not 0 < port < 65536:
        raise InputError(
            f"{option} {shown(url)} is not a ZeroMQ address: give {valid}", key=option, value=url, valid=valid
        )
    return url
