"""The meshcat server process: starting it, stopping it, and a ZeroMQ window to it."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import threading
from typing import Any

from ..errors import ViewerError


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


#: Runs meshcat's server in the child. On Linux it first asks the kernel to
#: SIGTERM it when its parent dies (PR_SET_PDEATHSIG, set after exec so no
#: preexec_fn is needed), and quits if the parent is already gone.
_SERVER_BOOT = """
import os, sys
parent = int(sys.argv[1])
if sys.platform.startswith("linux"):
    try:
        import ctypes, signal
        ctypes.CDLL(None).prctl(1, int(signal.SIGTERM))
    except Exception:
        pass
if os.getppid() != parent:
    sys.exit(0)
sys.argv = ["meshcat-server", "--zmq-url", sys.argv[2]]
import runpy
runpy.run_module("meshcat.servers.zmqserver", run_name="__main__")
"""


def _stop_process(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
    for stream in (proc.stdout, proc.stderr):
        if stream is not None:
            with contextlib.suppress(Exception):
                stream.close()


def _start_server(timeout: float) -> tuple[subprocess.Popen[bytes], str, str]:
    """Start ``meshcat.servers.zmqserver`` on 127.0.0.1: (process, zmq_url, web_url)."""
    zmq_url = f"tcp://127.0.0.1:{_free_port()}"
    args = [sys.executable, "-u", "-c", _SERVER_BOOT, str(os.getpid()), zmq_url]
    proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    lines: list[str] = []
    done = threading.Event()

    def reader() -> None:
        assert proc.stdout is not None
        for raw in proc.stdout:  # keeps draining after start-up so the pipe never fills
            if not done.is_set():
                lines.append(raw.decode("utf-8", "replace").strip())
                if any(x.startswith("web_url=") for x in lines):
                    done.set()
        done.set()

    threading.Thread(target=reader, name="meshcat-server-stdout", daemon=True).start()
    try:
        if not done.wait(timeout) or proc.poll() is not None:
            raise ViewerError(
                f"the meshcat server did not start within {timeout:g} s (exit code {proc.poll()}; output {lines!r})"
            )
        urls = dict(x.split("=", 1) for x in lines if "=" in x)
        if "zmq_url" not in urls or "web_url" not in urls:
            raise ViewerError(f"unexpected meshcat server output {lines!r}")
    except BaseException:
        _stop_process(proc)
        raise
    return proc, urls["zmq_url"], urls["web_url"]


class _ZmqWindow:
    """A meshcat window over ZeroMQ with timeouts (meshcat's own blocks forever
    when the server is gone) and no printing."""

    def __init__(self, zmq_url: str, timeout: float) -> None:
        import zmq

        self._zmq = zmq
        self._context: Any = zmq.Context.instance()
        self.zmq_url = zmq_url
        self._timeout_ms = int(timeout * 1000)
        self._socket = self._connect()

    def _connect(self) -> Any:
        s = self._context.socket(self._zmq.REQ)
        s.setsockopt(self._zmq.LINGER, 0)
        s.setsockopt(self._zmq.RCVTIMEO, self._timeout_ms)
        s.setsockopt(self._zmq.SNDTIMEO, self._timeout_ms)
        s.connect(self.zmq_url)
        return s

    def request(self, frames: list[bytes]) -> bytes:
        if self._socket is None:
            raise ViewerError("the viewer connection is closed")
        try:
            self._socket.send_multipart(frames)
            return bytes(self._socket.recv())
        except self._zmq.ZMQError as err:  # zmq.Again on timeout
            self._socket.close()
            self._socket = self._connect()
            raise ViewerError(f"no answer from the meshcat server at {self.zmq_url} ({err})") from err

    def send(self, command: Any) -> None:
        import umsgpack

        data = command.lower()
        reply = self.request([data["type"].encode(), data["path"].encode(), umsgpack.packb(data)])
        if reply != b"ok":
            raise ViewerError(f"the meshcat server refused {data['type']}: {reply[:200]!r}")

    def web_url(self) -> str:
        url = self.request([b"url"]).decode("utf-8")
        # as meshcat's own window does: reconnect after asking for the URL
        self._socket.close()
        self._socket = self._connect()
        return url

    def close(self) -> None:
        if self._socket is not None:
            self._socket.close()
            self._socket = None
