"""The page's time readout, play/pause, scrubber and legend, driven in headless Chromium."""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from vis_support import (
    CHROMIUM,
    changed_fraction,
    make_fake_result,
    needs_chromium,
    run_materials,
)

from dsc_framework.results.result import SimulationResult
from dsc_framework.visualization import (
    Playback,
    export_html,
)


class _Browser:
    """Headless Chromium driven over the DevTools protocol (``--remote-debugging-pipe``:
    JSON messages ending in a NUL byte, commands on fd 3, answers and events on fd 4),
    with one page open; :meth:`evaluate` runs JavaScript in it."""

    def __init__(self, profile: Path) -> None:
        import fcntl

        assert CHROMIUM is not None
        to_browser, from_browser = os.pipe(), os.pipe()
        # the child's fds 3 and 4, copied from fds that cannot be 3 or 4 themselves
        child_in = fcntl.fcntl(to_browser[0], fcntl.F_DUPFD_CLOEXEC, 10)
        child_out = fcntl.fcntl(from_browser[1], fcntl.F_DUPFD_CLOEXEC, 10)

        def wire() -> None:
            os.dup2(child_in, 3)
            os.dup2(child_out, 4)

        args = [
            CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync", "--hide-scrollbars",
            "--remote-debugging-pipe", f"--user-data-dir={profile}", "--window-size=800,600", "about:blank",
        ]  # fmt: skip
        self.proc = subprocess.Popen(
            args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            preexec_fn=wire, close_fds=False, start_new_session=True,
        )  # fmt: skip
        for fd in (to_browser[0], from_browser[1], child_in, child_out):
            os.close(fd)
        self._out, self._in = to_browser[1], from_browser[0]
        self._buffer = b""
        self._id = 0
        self._events: list[dict] = []
        self.session = None
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        self.session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        self.call("Page.enable")

    def _message(self) -> dict:
        while b"\0" not in self._buffer:
            chunk = os.read(self._in, 1 << 16)
            assert chunk, "chromium closed its DevTools pipe"
            self._buffer += chunk
        text, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(text)

    def call(self, method: str, **params: object) -> dict:
        self._id += 1
        message: dict = {"id": self._id, "method": method, "params": params}
        if self.session is not None:
            message["sessionId"] = self.session
        os.write(self._out, json.dumps(message).encode() + b"\0")
        while True:
            reply = self._message()
            if reply.get("id") == self._id:
                assert "error" not in reply, f"{method}: {reply['error']}"
                return reply["result"]
            self._events.append(reply)

    def open(self, url: str) -> None:
        """Navigate to ``url`` and return as soon as its load event fired."""
        self._events.clear()
        self.call("Page.navigate", url=url)
        while not any(e.get("method") == "Page.loadEventFired" for e in self._events):
            self._events.append(self._message())

    def screenshot(self) -> np.ndarray:
        """The page as RGB pixels."""
        import base64
        import io

        from PIL import Image

        png = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        with Image.open(io.BytesIO(png)) as im:
            return np.asarray(im.convert("RGB")).astype(int)

    def evaluate(self, expression: str) -> object:
        reply = self.call("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        assert "exceptionDetails" not in reply, reply["exceptionDetails"]
        return reply["result"].get("value")

    def close(self) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGKILL)  # the browser we started, and its helpers
        self.proc.wait()
        os.close(self._out)
        os.close(self._in)


@pytest.fixture
def browser(tmp_path: Path):
    b = _Browser(tmp_path / "profile-devtools")
    try:
        yield b
    finally:
        b.close()


_READOUT = "document.getElementById('dsc-time').textContent"
_AFTER_TWO_FRAMES = "new Promise(r => requestAnimationFrame(() => requestAnimationFrame(() => r(0))))"


def _readout_time(browser: _Browser) -> float:
    """The seconds the page's time readout shows ("t = 1.23 s of 2.00 s"), checked against its total."""
    text = browser.evaluate(_READOUT)
    m = re.fullmatch(r"t = (\d+\.\d\d) s of (\d+\.\d\d) s", str(text))
    assert m, text
    assert float(m.group(2)) == pytest.approx(browser.evaluate("dscPlayback.facts.duration"), abs=0.005)
    return float(m.group(1))


def _wait_for(browser: _Browser, predicate, what: str, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout  # a generous limit to give up, not a speed check
    while not predicate():
        assert time.monotonic() < deadline, f"{what}: not within {timeout} s"
        browser.evaluate(_AFTER_TWO_FRAMES)


@pytest.mark.slow
@needs_chromium
def test_page_time_readout_starts_at_zero_and_the_controls_work(
    tmp_path: Path, run2s: SimulationResult, browser: _Browser
) -> None:
    pb = Playback(run2s)
    page = export_html(run2s, tmp_path / "run.html")
    browser.open(page.as_uri())
    # right after load the motion is at its start (the clock starts once the scene is drawn) ...
    assert _readout_time(browser) < 0.3
    # ... and it plays: the readout advances, and it shows the animation's time
    _wait_for(browser, lambda: _readout_time(browser) > 0.5, "the time readout did not advance")
    assert browser.evaluate("document.getElementById('dsc-play').textContent") == "Pause"
    shown, now = _readout_time(browser), float(browser.evaluate("dscPlayback.time()"))  # type: ignore[arg-type]
    assert abs(shown - now) < 0.3  # a frame or two apart at most
    # the scrubber seeks: it pauses there, and the robot is drawn in its pose at that time
    browser.evaluate("var s = document.getElementById('dsc-scrub'); s.value = 1.5; s.dispatchEvent(new Event('input'))")
    browser.evaluate(_AFTER_TWO_FRAMES)
    browser.evaluate(_AFTER_TWO_FRAMES)
    assert browser.evaluate(_READOUT) == "t = 1.50 s of 2.00 s"
    assert browser.evaluate("document.getElementById('dsc-play').textContent") == "Play"
    drawn = browser.evaluate(
        "viewer.animator.mixer.update(0); "
        "viewer.scene_tree.find(['meshcat', 'dsc', 'dsc', 'robot', 'arm1_joint2']).object.position.toArray()"
    )
    clips = {a["path"]: a["clip"] for a in pb.animation().lower()}
    track = {tr["name"]: tr for tr in clips["/meshcat/dsc/dsc/robot/arm1_joint2"]["tracks"]}
    np.testing.assert_allclose(drawn, track[".position"]["keys"][45]["value"], atol=1e-6)  # frame 1.5 * 30
    # the play button resumes from there, and the run ends at its end
    browser.evaluate("document.getElementById('dsc-play').click()")
    _wait_for(browser, lambda: browser.evaluate("document.getElementById('dsc-play').textContent") == "Play", "end")
    assert browser.evaluate(_READOUT) == "t = 2.00 s of 2.00 s"
    # the space bar plays (from the start, once at the end) and pauses; so does meshcat's own Play button
    space = "document.body.dispatchEvent(new KeyboardEvent('keydown', {key: ' ', bubbles: true}))"
    button = "document.getElementById('dsc-play').textContent"
    browser.evaluate(space)
    assert browser.evaluate(button) == "Pause" and _readout_time(browser) < 2.0
    browser.evaluate(space)
    assert browser.evaluate(button) == "Play"
    browser.evaluate("viewer.animator.play()")
    browser.evaluate(_AFTER_TWO_FRAMES)
    assert browser.evaluate(button) == "Pause" and browser.evaluate("viewer.animator.playing") is False


@pytest.mark.slow
@needs_chromium
def test_page_legend_shows_the_run_colours_and_hides_runs(tmp_path: Path, browser: _Browser) -> None:
    runs = [make_fake_result(1.0), make_fake_result(1.0, controller="smc", error=0.2)]
    runs.append(make_fake_result(1.0, controller="ctc", error=0.1))
    pb = Playback(runs)
    colours, _, paths = run_materials(pb)
    page = export_html(runs, tmp_path / "three.html")
    browser.open(page.as_uri() + "#t=0.5")
    swatches = browser.evaluate(
        "Array.from(document.querySelectorAll('#dsc-legend label')).map(l => [l.querySelector('input').dataset.run,"
        " getComputedStyle(l.querySelector('.dsc-swatch')).backgroundColor, l.textContent])"
    )
    assert [s[0] for s in swatches] == ["dsc", "smc", "ctc"]  # type: ignore[index, union-attr]
    for i, (label, css, _) in enumerate(swatches):  # type: ignore[misc, union-attr]
        rgb = tuple(int(x) for x in re.fullmatch(r"rgb\((\d+), (\d+), (\d+)\)", css).groups())  # type: ignore[union-attr]
        colour = (rgb[0] << 16) + (rgb[1] << 8) + rgb[2]
        assert {colour} == paths[label]  # the swatch is the colour of the run's tool paths ...
        if i:
            assert {colour} == colours[label]  # ... and of its ghost robot
    # dark text on a light panel
    text, panel = browser.evaluate(
        "var e = document.getElementById('dsc-legend'), c = getComputedStyle(e); [c.color, c.backgroundColor]"
    )  # type: ignore[misc]
    luminance = [sum(float(x) for x in re.findall(r"[\d.]+", v)[:3]) / 3 for v in (text, panel)]
    assert luminance[0] < 60 and luminance[1] > 200, (text, panel)

    # the checkboxes show and hide whole runs: the ghosts are drawn, and seen once the first run is hidden
    def visible(label: str) -> object:
        return browser.evaluate(f"viewer.scene_tree.find(['meshcat', 'dsc', '{label}']).object.visible")

    def toggle(label: str) -> np.ndarray:
        browser.evaluate(f"document.querySelector('#dsc-legend input[data-run=\"{label}\"]').click()")
        browser.evaluate(_AFTER_TWO_FRAMES)
        return browser.screenshot()

    everything = browser.screenshot()
    assert [visible(r) for r in ("dsc", "smc", "ctc")] == [True, True, True]
    ghosts = toggle("dsc")
    assert [visible(r) for r in ("dsc", "smc", "ctc")] == [False, True, True]
    assert changed_fraction(everything, ghosts) > 0.003, "hiding the first run changed nothing"
    toggle("smc")
    nothing = toggle("ctc")
    assert [visible(r) for r in ("dsc", "smc", "ctc")] == [False, False, False]
    assert changed_fraction(ghosts, nothing) > 0.003, "the ghost robots are not seen"
    assert (
        changed_fraction(toggle("dsc"), everything) > 0.003
    )  # the first run alone: the ghosts showed where they differ


# ====================================================================== live viewer
