"""The meshcat server process: starting it, stopping it, and a ZeroMQ window to it."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import threading
from typing import Any

from ..errors import InputError, ViewerError


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


#: Runs meshcat's server in the child. On Linux it first asks the kernel to
#: SIGTERM it when its parent dies (PR_SET_PDEATHSIG, set after exec so no
#: preexec_fn is needed), and quits if the parent is already gone. meshcat's
#: own ``meshcat-server`` binds its web server to every interface; here it
#: listens on the given host only (loopback unless asked: our choice), and the
#: ZeroMQ command socket stays on 127.0.0.1.
_SERVER_BOOT = """
import os, sys
parent, zmq_url, host = int(sys.argv[1]), sys.argv[2], sys.argv[3]
if sys.platform.startswith("linux"):
    try:
        import ctypes, signal
        ctypes.CDLL(None).prctl(1, int(signal.SIGTERM))
    except Exception:
        pass
if os.getppid() != parent:
    sys.exit(0)
import warnings
warnings.filterwarnings("ignore", category=DeprecationWarning)
import tornado.web
from meshcat.servers.zmqserver import ZMQWebSocketBridge
listen = tornado.web.Application.listen
def listen_on_host(self, port, address=host, **kwargs):
    return listen(self, port, address=address, **kwargs)
tornado.web.Application.listen = listen_on_host
bridge = ZMQWebSocketBridge(zmq_url=zmq_url, host=host)
print("zmq_url=" + bridge.zmq_url, flush=True)
print("web_url=" + bridge.web_url, flush=True)
try:
    bridge.run()
except KeyboardInterrupt:
    pass
"""

#: The viewer's default web host: this machine only.
LOOPBACK = "127.0.0.1"


def check_host(host: str) -> str:
    """``host`` as an address the web server can listen on (an IP address, or
    a host name that resolves); :class:`InputError` names it otherwise."""
    try:
        socket.getaddrinfo(host, None, proto=socket.IPPROTO_TCP)
    except (socket.gaierror, UnicodeError, ValueError) as err:
        raise InputError(
            f"host {host!r} is not an address of this machine ({err}); use 127.0.0.1 (this machine only, "
            "the default), 0.0.0.0 (every network interface) or one of this machine's addresses",
            key="host",
            value=host,
            valid="an IP address or host name",
        ) from None
    return host


def stop_process(proc: subprocess.Popen[bytes]) -> None:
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


def start_server(timeout: float, host: str = LOOPBACK) -> tuple[subprocess.Popen[bytes], str, str]:
    """Start meshcat's server, its web page on ``host``: (process, zmq_url, web_url)."""
    zmq_url = f"tcp://127.0.0.1:{_free_port()}"
    args = [sys.executable, "-u", "-c", _SERVER_BOOT, str(os.getpid()), zmq_url, check_host(host)]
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
        stop_process(proc)
        raise
    return proc, urls["zmq_url"], bracketed(urls["web_url"], host)


def bracketed(url: str, host: str) -> str:
    """``url`` with an IPv6 ``host`` in brackets, as URLs write it (meshcat's server does not)."""
    if ":" in host and not host.startswith("["):
        return url.replace(f"//{host}:", f"//[{host}]:", 1)
    return url


class ZmqWindow:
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
