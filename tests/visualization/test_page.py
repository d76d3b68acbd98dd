"""The self-contained HTML page: offline, atomic, and drawn in headless Chromium."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
from vis_support import (
    CHROMIUM,
    changed_fraction,
    make_panda_run,
    needs_chromium,
    needs_robot_data,
)

from dsc_framework import InputError
from dsc_framework.results.result import SimulationResult
from dsc_framework.visualization import (
    export_html,
)

_REMOTE_LOAD = re.compile(
    r"""<(?:script|img|iframe|audio|video|source|embed)\b[^>]*\bsrc\s*=\s*["']?\s*(?:https?:)?//"""
    r"""|<link\b[^>]*\bhref\s*=\s*["']?\s*(?:https?:)?//"""
    r"""|@import\s+(?:url\()?\s*["']?\s*(?:https?:)?//"""
    r"""|url\(\s*["']?\s*(?:https?:)?//""",
    re.IGNORECASE,
)


def test_export_html_is_self_contained(tmp_path: Path, run2s: SimulationResult) -> None:
    out = export_html(run2s, tmp_path / "sub" / "dsc.html")
    assert out == tmp_path / "sub" / "dsc.html"
    assert [p.name for p in out.parent.iterdir()] == ["dsc.html"]  # no temporary file left
    text = out.read_text(encoding="utf-8")
    assert 200_000 < len(text.encode()) < 3_000_000
    assert text.startswith("<!DOCTYPE html>")
    assert _REMOTE_LOAD.search(text) is None
    assert "<script src" not in text.lower() and "<link" not in text.lower()
    # the only URL-like strings in the page are in meshcat's bundled viewer
    # script and never fetched: the XHTML namespace (an argument of
    # document.createElementNS) and the template of Viewer.connect()'s
    # websocket address (the page never calls connect)
    urls = set(re.findall(r"(?:https?|wss?)://[^\s\"'<>)]*", text))
    assert urls <= {"http://www.w3.org/1999/xhtml", "ws://${location.host}`"}, urls
    facts = json.loads(re.search(r"var facts = (\{.*?\});\n", text).group(1))  # type: ignore[union-attr]
    assert facts["frames"] == 61 and facts["duration"] == pytest.approx(2.0) and facts["runs"] == ["dsc"]


def test_export_html_accepts_run_files_and_replaces_atomically(tmp_path: Path, run2s: SimulationResult) -> None:
    run_file = run2s.save(tmp_path / "dsc.npz")
    out = tmp_path / "page.html"
    out.write_text("old")
    export_html(run_file, out, fps=10)
    assert "var viewer = new MeshCat.Viewer" in out.read_text(encoding="utf-8")
    with pytest.raises(InputError):
        export_html(tmp_path / "missing.npz", out)
    assert "MeshCat.Viewer" in out.read_text(encoding="utf-8")  # a failed export leaves the old file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dsc.npz", "page.html"]


# ---------------------------------------------------------------------- browser
def _chromium(url: str, tmp_path: Path, name: str, *, budget_ms: int, netlog: Path | None = None) -> Path:
    """Screenshot ``url`` in headless Chromium after ``budget_ms`` of virtual time."""
    assert CHROMIUM is not None
    profile = tmp_path / f"profile-{name}"
    out = tmp_path / f"{name}.png"
    args = [
        CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
        "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--hide-scrollbars", f"--user-data-dir={profile}", "--window-size=800,600",
        f"--virtual-time-budget={budget_ms}", f"--screenshot={out}",
    ]  # fmt: skip
    if netlog is not None:
        args += [f"--log-net-log={netlog}", "--net-log-capture-mode=Default"]
    proc = subprocess.Popen(
        [*args, url], stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        start_new_session=True,
    )  # fmt: skip
    try:
        log, _ = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the browser we started, and its helpers
        proc.communicate()
        pytest.fail(f"chromium did not finish screenshotting {url} within 120 s")
    shutil.rmtree(profile, ignore_errors=True)
    assert out.is_file(), f"chromium wrote no screenshot (exit {proc.returncode}):\n{log.decode()[-2000:]}"
    return out


def _pixels(png: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(png) as im:
        return np.asarray(im.convert("RGB")).astype(int)


def _assert_robot_drawn(img: np.ndarray) -> None:
    """Not blank, and both arms visible in their URDF colours."""
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200
    assert img.std() > 20
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    orange = (r > 170) & (g > 50) & (g < 150) & (b < 90)  # arm1_color
    blue = (r < 40) & (g > 60) & (b > 120) & (b - r > 100)  # arm2_color
    assert orange.sum() > 500, "arm 1 (orange) not visible"
    assert blue.sum() > 500, "arm 2 (blue) not visible"


def _page_requests(netlog: Path) -> list[str]:
    """http(s)/ws(s) requests the page made (the browser's own background
    requests have no origin and are left out)."""
    log = json.loads(netlog.read_text(encoding="utf-8"))
    names = {v: k for k, v in log["constants"]["logEventTypes"].items()}
    found = []
    for event in log["events"]:
        params = event.get("params") or {}
        url = params.get("url")
        if names.get(event["type"]) == "URL_REQUEST_START_JOB" and isinstance(url, str):
            if re.match(r"(?:https?|wss?)://", url) and params.get("initiator") != "not an origin":
                found.append(url)
    return found


@pytest.mark.slow
@needs_chromium
def test_exported_page_plays_offline_in_chromium(tmp_path: Path, run2s: SimulationResult) -> None:
    page = export_html(run2s, tmp_path / "run.html")
    url = page.as_uri()
    # 1. paused at two animation times (the page's #t=SECONDS seeks and pauses)
    early = _pixels(_chromium(url + "#t=0.2", tmp_path, "seek-early", budget_ms=1500))
    late = _pixels(_chromium(url + "#t=1.8", tmp_path, "seek-late", budget_ms=1500))
    end = _pixels(_chromium(url + "#t=2.0", tmp_path, "seek-end", budget_ms=1500))
    for img in (early, late, end):
        _assert_robot_drawn(img)
    assert changed_fraction(early, late) > 0.003, "the robot did not move between t = 0.2 s and t = 1.8 s"
    # 2. autoplay: the page plays on load; screenshots after two virtual-time budgets differ
    netlog = tmp_path / "net.json"
    playing = _pixels(_chromium(url, tmp_path, "play-300ms", budget_ms=300, netlog=netlog))
    done = _pixels(_chromium(url, tmp_path, "play-6000ms", budget_ms=6000))  # margin for a loaded machine
    _assert_robot_drawn(playing)
    _assert_robot_drawn(done)
    assert changed_fraction(playing, done) > 0.003, "autoplay did not move the robot"
    # (where autoplay stands after a virtual-time budget depends on how fast the
    # machine is: the page's clock is performance.now(); the readout and the end
    # of the motion are checked in test_page_controls.py)
    # 3. nothing was fetched from the network
    assert _page_requests(netlog) == []


@pytest.mark.slow
@needs_chromium
@needs_robot_data
def test_mesh_robot_page_is_drawn_and_framed_in_chromium(tmp_path: Path) -> None:
    """The Panda page (meshes shared between its three runs) draws the robot,
    whole: its pixels fill a good part of the view and touch no border."""
    runs = [make_panda_run(c, swing=s) for c, s in (("dsc", 0.3), ("smc", 0.25), ("ctc", 0.35))]
    page = export_html(runs, tmp_path / "panda.html")
    scene_only = tmp_path / "panda-scene.html"  # the page without its legend and controls panels
    scene_only.write_text(
        page.read_text(encoding="utf-8").replace("</body>", "<style>.dsc-panel { display: none; }</style></body>"),
        encoding="utf-8",
    )
    img = _pixels(_chromium(scene_only.as_uri() + "#t=0.25", tmp_path, "panda", budget_ms=3000))
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    neutral = (np.abs(r - g) < 20) & (np.abs(g - b) < 20)  # the background is a blue gradient
    robot = neutral & ((r > 185) | (r < 90))  # white shells, dark joints (not the grey grid lines)
    robot[:20] = False  # meshcat's "Open Controls" bar
    rows, cols = np.nonzero(robot)
    assert rows.size > 20_000, "the robot is not drawn"
    height, width = robot.shape
    assert rows.min() > 32 and rows.max() < height - 3 and cols.min() > 3 and cols.max() < width - 3, "cut off"
    assert rows.max() - rows.min() > 0.5 * height, "the robot is drawn too small"


@needs_chromium
def test_page_request_detector_sees_remote_loads(tmp_path: Path) -> None:
    """The network check above is not vacuous: a page that loads a remote image is caught."""
    page = tmp_path / "remote.html"
    page.write_text('<html><body><img src="http://example.invalid/x.png"></body></html>')
    netlog = tmp_path / "net.json"
    _chromium(page.as_uri(), tmp_path, "remote", budget_ms=500, netlog=netlog)
    assert _page_requests(netlog) == ["http://example.invalid/x.png"]
