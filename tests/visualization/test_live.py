"""The live viewer: serving, stopping, loopback only, deterministic pages, and its server's life."""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from vis_support import (
    make_fake_result,
)

from dsc_framework import InputError
from dsc_framework.results.result import SimulationResult
from dsc_framework.visualization import (
    LivePlayer,
    Playback,
    ViewerError,
    export_html,
    play,
    stop_all,
)
from dsc_framework.visualization.live import LIVE_PLAYERS


def _gone(proc: subprocess.Popen) -> bool:
    if proc.poll() is None:
        return False
    try:
        os.kill(proc.pid, 0)
    except ProcessLookupError:
        return True
    return False  # pragma: no cover - a zombie would mean nobody waited


def test_live_player_serves_and_stops(run2s: SimulationResult) -> None:
    with LivePlayer() as player:
        proc = player.server_process
        assert proc is not None and proc.poll() is None
        assert re.match(r"http://127\.0\.0\.1:\d+/static/$", player.url)
        assert re.match(r"tcp://127\.0\.0\.1:\d+$", player.zmq_url)
        pb = player.show([run2s, make_fake_result(2.0, controller="smc", error=0.2)])
        assert pb.labels == ["dsc", "smc"]
        assert player.play(speed=2.0) == pytest.approx(1.0)
        assert player.play(loop=True) == math.inf
        player.wait(timeout=0.3)  # keeps serving for 0.3 s, then returns
        assert proc.poll() is None  # and the server still serves
        with urllib.request.urlopen(player.url, timeout=10) as resp:
            assert resp.status == 200
            assert b"MeshCat" in resp.read()
        # a second client of the same server (zmq_url) neither owns nor stops it
        with LivePlayer(zmq_url=player.zmq_url) as other:
            assert other.url == player.url and other.server_process is None
            other.show(run2s)
        assert proc.poll() is None
    assert player.closed and _gone(proc)
    player.close()  # idempotent
    with pytest.raises(ViewerError, match="closed"):
        player.show(run2s)


def test_play_returns_the_url_and_stop_all_ends_the_server(run2s: SimulationResult, capsys) -> None:
    url = play(run2s, loop=True, speed=0.5)
    assert capsys.readouterr().out == ""  # prints nothing
    procs = [p.server_process for p in LIVE_PLAYERS]
    assert len(procs) == 1
    with urllib.request.urlopen(url, timeout=10) as resp:
        assert resp.status == 200
    stop_all()
    assert all(p is not None and _gone(p) for p in procs)


def _listening(port: int) -> set[str]:
    """The local addresses listening on TCP ``port`` (Linux: /proc/net/tcp, tcp6)."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table, encoding="ascii") as fh:
            for line in fh.readlines()[1:]:
                local, state = line.split()[1], line.split()[3]
                address, hexport = local.split(":")
                if state == "0A" and int(hexport, 16) == port:  # 0A: LISTEN
                    raw = bytes.fromhex(address)
                    if len(raw) == 4:
                        found.add(".".join(str(b) for b in raw[::-1]))
                    else:  # four little-endian 32-bit words
                        words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
                        import ipaddress

                        found.add(str(ipaddress.IPv6Address(words)))
    return found


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/net")
def test_live_viewer_listens_on_loopback_only_unless_asked(run2s: SimulationResult) -> None:
    with LivePlayer() as player:
        web_port = int(re.search(r":(\d+)/static/$", player.url).group(1))  # type: ignore[union-attr]
        zmq_port = int(player.zmq_url.rsplit(":", 1)[1])
        assert _listening(web_port) == {"127.0.0.1"}
        assert _listening(zmq_port) == {"127.0.0.1"}
    with LivePlayer(host="0.0.0.0") as player:  # asked for: every interface; commands stay local
        web_port = int(re.search(r":(\d+)/static/$", player.url).group(1))  # type: ignore[union-attr]
        assert _listening(web_port) == {"0.0.0.0"}
        assert _listening(int(player.zmq_url.rsplit(":", 1)[1])) == {"127.0.0.1"}


def test_bad_viewer_host_is_input_error() -> None:
    with pytest.raises(InputError, match="host 'no such host!' is not an address") as info:
        LivePlayer(host="no such host!")
    assert info.value.key == "host" and info.value.value == "no such host!"


def test_pages_of_one_run_are_byte_identical_and_anonymous(tmp_path: Path, run2s: SimulationResult) -> None:
    import uuid

    a = export_html(run2s, tmp_path / "a.html")
    b = export_html(make_fake_result(2.0), tmp_path / "b.html")
    assert a.read_bytes() == b.read_bytes()
    text = a.read_text()
    node = f"{uuid.getnode():012x}"
    assert node not in text and node.upper() not in text  # meshcat's uuid1 carries the MAC address
    import umsgpack

    ids = set()
    for command in Playback(run2s).commands():
        ids.update(re.findall(rb"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}", command))
        umsgpack.unpackb(command)  # still valid msgpack
    assert ids and all(i.startswith(b"00000000-0000-4000-8000-") for i in ids)


def test_live_player_bad_input_leaves_no_server(tmp_path: Path) -> None:
    before = set(LIVE_PLAYERS)
    with pytest.raises(InputError, match="not found"):
        play(tmp_path / "missing.npz")
    assert set(LIVE_PLAYERS) == before
    with LivePlayer() as player:
        proc = player.server_process
        with pytest.raises(InputError, match="show"):
            player.play()
    assert proc is not None and _gone(proc)


def test_no_server_at_zmq_url_is_viewer_error() -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # nothing listens there once closed
    with pytest.raises(ViewerError, match="no answer"):
        LivePlayer(zmq_url=f"tcp://127.0.0.1:{port}", timeout=0.5)


@pytest.mark.slow
def test_server_dies_with_its_parent(tmp_path: Path) -> None:
    """Even when the Python process is killed (no atexit), the server goes."""
    script = "from dsc_framework.visualization import LivePlayer\nimport time\np = LivePlayer()\n"
    script += "print(p.server_process.pid, flush=True)\ntime.sleep(120)\n"
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        server_pid = int(parent.stdout.readline())  # type: ignore[union-attr]
        os.kill(server_pid, 0)  # alive
    finally:
        parent.kill()
        parent.wait()
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline:
        try:
            os.kill(server_pid, 0)
        except ProcessLookupError:
            return
        # the orphan is re-parented (to init or a subreaper) which reaps it
        time.sleep(0.1)
    pytest.fail(f"meshcat server {server_pid} outlived its killed parent")


# ====================================================================== bad input
