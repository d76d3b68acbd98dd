"""The live viewer: :class:`LivePlayer`, :func:`play` and :func:`stop_all`."""

from __future__ import annotations

import contextlib
import math
import os
import subprocess
import time
import weakref
from collections.abc import Iterable

from ..errors import InputError, ViewerError
from .backend import load_meshcat
from .frames import DEFAULT_FPS, check_speed
from .inputs import PathsLike, RunLike
from .scene import SCENE_ROOT, Playback
from .server import LOOPBACK, ZmqWindow, start_server, stop_process


class LivePlayer:
    """A live meshcat viewer on localhost for one or several runs.

    With ``zmq_url=None`` it starts its own meshcat server (a subprocess,
    stopped by :meth:`close`, at interpreter exit, and - on Linux - when this
    process dies), its web page served on ``host`` only (default 127.0.0.1:
    this machine; ``"0.0.0.0"`` opens it to the network); otherwise it connects to the running server at ``zmq_url``
    (e.g. ``"tcp://127.0.0.1:6000"``) and leaves it running. Nothing is
    printed; the browser address is :attr:`url`.

    Example::

        with LivePlayer() as player:
            player.show(["results/dsc.npz", "results/smc.npz"])
            print(player.url)
            player.play(loop=True, speed=0.5)
            player.wait()              # serve until Ctrl-C
    """

    def __init__(
        self,
        zmq_url: str | None = None,
        *,
        open_browser: bool = False,
        timeout: float = 20.0,
        host: str = LOOPBACK,
    ) -> None:
        meshcat = load_meshcat()

        self._proc: subprocess.Popen[bytes] | None = None
        self._window: ZmqWindow | None = None
        self._finalizer: weakref.finalize | None = None
        self._playback: Playback | None = None
        if zmq_url is None:
            self._proc, zmq_url, web_url = start_server(timeout, host)
            self._finalizer = weakref.finalize(self, stop_process, self._proc)
        try:
            self._window = ZmqWindow(zmq_url, timeout)
            self.url: str = web_url if self._proc is not None else self._window.web_url()
            self.zmq_url: str = zmq_url
            self.vis = meshcat.Visualizer(window=self._window)
        except BaseException:
            self.close()
            raise
        if open_browser:
            import webbrowser

            webbrowser.open(self.url, new=2)

    @property
    def server_process(self) -> subprocess.Popen[bytes] | None:
        """The server subprocess this player started (None when connected to another)."""
        return self._proc

    @property
    def closed(self) -> bool:
        return self._window is None

    def show(
        self,
        results: RunLike | Iterable[RunLike],
        *,
        fps: float = DEFAULT_FPS,
        urdf: str | os.PathLike[str] | None = None,
        package_dirs: PathsLike = None,
    ) -> Playback:
        """Draw the runs (replacing what was shown), at their first frame."""
        self._check_open()
        playback = Playback(results, fps=fps, urdf=urdf, package_dirs=package_dirs)
        playback.draw(self.vis, play=False)
        self._playback = playback
        return playback

    def play(self, loop: bool = False, speed: float = 1.0) -> float:
        """Play the shown runs from the start in every connected browser (and
        in browsers that connect later) at ``speed`` times real time; returns
        at once with the playing time [s] (``inf`` with ``loop``)."""
        self._check_open()
        if self._playback is None:
            raise InputError("nothing to play: call show(results) first")
        speed = check_speed(speed)
        repetitions = float("inf") if loop else 1
        animation = self._playback.animation(speed, root=self.vis[SCENE_ROOT].path.entries)
        self.vis.set_animation(animation, play=True, repetitions=repetitions)
        return float("inf") if loop else self._playback.duration / speed

    def wait(self, timeout: float | None = None) -> None:
        """Keep serving until Ctrl-C (or ``timeout`` seconds): a browser that
        connects meanwhile plays the runs from the start. Returns on Ctrl-C."""
        end = math.inf if timeout is None else time.monotonic() + max(0.0, float(timeout))
        with contextlib.suppress(KeyboardInterrupt):
            while time.monotonic() < end and self._proc_alive():
                time.sleep(min(0.2, max(0.0, end - time.monotonic())))

    def _proc_alive(self) -> bool:
        return self._window is not None and (self._proc is None or self._proc.poll() is None)

    def close(self) -> None:
        """Disconnect and stop the server this player started (idempotent)."""
        if self._window is not None:
            self._window.close()
            self._window = None
        if self._finalizer is not None:
            self._finalizer()  # stops the server once
            self._finalizer = None
        LIVE_PLAYERS.discard(self)

    def _check_open(self) -> None:
        if self._window is None:
            raise ViewerError("the live player is closed")

    def __enter__(self) -> LivePlayer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self.closed else self.url
        return f"LivePlayer({state})"


LIVE_PLAYERS: set[LivePlayer] = set()


def play(
    results: RunLike | Iterable[RunLike],
    *,
    zmq_url: str | None = None,
    loop: bool = False,
    speed: float = 1.0,
    open_browser: bool = False,
    fps: float = DEFAULT_FPS,
    urdf: str | os.PathLike[str] | None = None,
    package_dirs: PathsLike = None,
    host: str = LOOPBACK,
) -> str:
    """Show and play runs (results or run files) in a live meshcat viewer and
    return its web URL at once (nothing is printed).

    ``host``: see :class:`LivePlayer`. The viewer keeps serving after the call - until :func:`stop_all` or the
    interpreter exits - so a browser opened later still plays the runs from
    the start. For a blocking CLI use :class:`LivePlayer` and its ``wait``.
    """
    player = LivePlayer(zmq_url, host=host)
    try:
        player.show(results, fps=fps, urdf=urdf, package_dirs=package_dirs)
        player.play(loop=loop, speed=speed)
    except BaseException:
        player.close()
        raise
    LIVE_PLAYERS.add(player)
    if open_browser:
        import webbrowser

        webbrowser.open(player.url, new=2)
    return player.url


def stop_all() -> None:
    """Close every viewer :func:`play` left running (and their servers)."""
    for player in list(LIVE_PLAYERS):
        player.close()
