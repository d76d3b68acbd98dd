"""Export of runs as a self-contained HTML playback file."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from ..fileio import atomic_write_text
from .frames import DEFAULT_FPS
from .inputs import PathsLike, RunLike
from .scene import Playback


def export_html(
    result: RunLike | Iterable[RunLike],
    path: str | os.PathLike[str],
    *,
    fps: float = DEFAULT_FPS,
    package_dirs: PathsLike = None,
    urdf: str | os.PathLike[str] | None = None,
    loop: bool = False,
    title: str | None = None,
) -> Path:
    """Write a self-contained HTML playback of a run (or several) to ``path``.

    The file inlines meshcat's viewer and the scene; it opens offline from
    disk (no server) and plays the motion at its true time scale from t = 0,
    ``fps`` frames per second of motion time (``loop`` repeats it), with a
    time readout, a play/pause button, a scrubber and a legend whose
    checkboxes show and hide each run. ``page.html#t=T`` opens it paused at
    ``T`` seconds. Written atomically (temporary file in
    the same folder, then ``os.replace``).

    Args:
        result: a result, a run file path, or a sequence of them.
        path: the HTML file to write (folders are created).
        fps, package_dirs, urdf: see :class:`Playback`.

    Returns:
        The path written.

    Raises:
        InputError, ModelError: see :class:`Playback`.
    """
    text = Playback(result, fps=fps, urdf=urdf, package_dirs=package_dirs).html(loop=loop, title=title)
    return atomic_write_text(path, text)
