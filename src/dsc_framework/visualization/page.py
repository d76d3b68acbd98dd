"""The self-contained HTML page: meshcat's viewer script inlined, the scene embedded."""

from __future__ import annotations

import base64
import html as html_lib
import json
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ViewerError
from .backend import load_meshcat
from .camera import to_three
from .recording import share_payloads
from .style import REFERENCE_COLOR, run_color

if TYPE_CHECKING:
    from ..results.result import SimulationResult
    from .scene import Playback


def _viewer_js() -> str:
    meshcat = load_meshcat()

    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    try:
        js = path.read_text(encoding="utf-8")
    except OSError as err:  # pragma: no cover - broken meshcat installation
        raise ViewerError(f"meshcat's viewer script is missing: {path} ({err})") from err
    return js.replace("</script", "<\\/script")


_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<meta name="generator" content="dsc_framework.visualization">
<title>{title}</title>
<style>
body {{ margin: 0; overflow: hidden; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
.dsc-panel {{ position: absolute; font: 13px/1.45 sans-serif; color: #16181d; background: rgba(255, 255, 255, 0.93);
  border: 1px solid #6b7280; border-radius: 5px; box-shadow: 0 1px 4px rgba(0, 0, 0, 0.35); padding: 5px 9px; }}
#dsc-legend {{ left: 8px; top: 8px; }}
#dsc-legend label {{ display: block; cursor: pointer; white-space: nowrap; }}
#dsc-legend .dsc-note {{ color: #3d4350; }}
.dsc-swatch {{ display: inline-block; width: 22px; height: 10px; margin: 0 5px 0 2px; vertical-align: -1px;
  border: 1px solid #16181d; }}
.dsc-dashed {{ background: repeating-linear-gradient(90deg, #{reference:06x} 0 5px, transparent 5px 8px); }}
#dsc-controls {{ left: 50%; bottom: 10px; transform: translateX(-50%); display: flex; align-items: center; gap: 9px;
  width: min(640px, 86vw); }}
#dsc-play {{ font: inherit; min-width: 62px; }}
#dsc-scrub {{ flex: 1; }}
#dsc-time {{ font-variant-numeric: tabular-nums; white-space: nowrap; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="dsc-legend" class="dsc-panel">{legend}</div>
<div id="dsc-controls" class="dsc-panel">
<button id="dsc-play" type="button">Play</button>
<input id="dsc-scrub" type="range" min="0" max="{duration}" step="0.001" value="0" aria-label="motion time [s]">
<span id="dsc-time"></span>
</div>
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  // meshcat commands (msgpack, base64): each is a list of pieces, strings of
  // its own bytes and numbers that stand for a piece of "shared" (the meshes
  // several robots have in common, stored once)
  var shared = [
{shared}
  ];
  var commands = [
{commands}
  ];
  function bytes(b64) {{
    var s = atob(b64), a = new Uint8Array(s.length);
    for (var i = 0; i < s.length; i++) a[i] = s.charCodeAt(i);
    return a;
  }}
  shared = shared.map(bytes);
  function command(pieces) {{
    var chunks = pieces.map(function (p) {{ return typeof p === "number" ? shared[p] : bytes(p); }});
    if (chunks.length === 1) return chunks[0];
    var size = 0, at = 0;
    chunks.forEach(function (c) {{ size += c.length; }});
    var out = new Uint8Array(size);
    chunks.forEach(function (c) {{ out.set(c, at); at += c.length; }});
    return out;
  }}
  for (var i = 0; i < commands.length; i++) viewer.handle_command_bytearray(command(commands[i]));
  var facts = {facts};
  var cam = facts.camera;
  viewer.camera.position.set(cam.position[0], cam.position[1], cam.position[2]);
  viewer.controls.target.set(cam.target[0], cam.target[1], cam.target[2]);
  viewer.controls.update();

  // The page keeps the motion time itself and shows it through meshcat's
  // animator (seek), whose own clock stays stopped: meshcat starts that clock
  // when the animation command is read, so the time the page then takes to
  // draw its first frames would be skipped. The clock here starts after the
  // first frame is drawn, and stops while the page is hidden (the browser
  // draws no frames then). Our choice.
  viewer.animator.pause();
  var end = facts.duration, now = 0, playing = false, last = null;
  var button = document.getElementById("dsc-play");
  var scrub = document.getElementById("dsc-scrub");
  var readout = document.getElementById("dsc-time");
  function show(t) {{
    now = Math.max(0, Math.min(end, t));
    viewer.animator.seek(now);
    scrub.value = now;
    readout.textContent = "t = " + now.toFixed(2) + " s of " + end.toFixed(2) + " s";
  }}
  function setPlaying(on) {{
    if (on && now >= end) show(0);
    playing = on;
    last = null;
    button.textContent = on ? "Pause" : "Play";
  }}
  function tick() {{
    var stamp = window.performance.now();
    window.requestAnimationFrame(tick);
    if (viewer.animator.playing) {{ viewer.animator.pause(); setPlaying(true); }}  // meshcat's own Play button
    if (!playing) return;
    if (last !== null) {{
      var t = now + (stamp - last) / 1000;
      if (t >= end && facts.loop && end > 0) t %= end;
      show(t);
      if (now >= end) setPlaying(false);
    }}
    last = stamp;
  }}
  document.addEventListener("visibilitychange", function () {{ last = null; }});
  button.addEventListener("click", function () {{ setPlaying(!playing); }});
  scrub.addEventListener("input", function () {{ setPlaying(false); show(parseFloat(scrub.value)); }});
  document.addEventListener("keydown", function (e) {{
    if (e.key === " " && !/^(BUTTON|INPUT)$/.test(e.target.tagName)) {{ e.preventDefault(); setPlaying(!playing); }}
  }});
  // the legend's checkboxes show and hide whole runs
  var boxes = document.querySelectorAll("#dsc-legend input[data-run]");
  for (var b = 0; b < boxes.length; b++) {{
    boxes[b].addEventListener("change", function (e) {{
      viewer.scene_tree.find(facts.root.concat([e.target.getAttribute("data-run")])).object.visible = e.target.checked;
      viewer.set_dirty();
    }});
  }}
  function seek(t) {{ setPlaying(false); show(t); }}
  window.dscPlayback = {{ facts: facts, seek: seek, play: function () {{ setPlaying(true); }},
    pause: function () {{ setPlaying(false); }}, time: function () {{ return now; }} }};
  show(0);
  viewer.set_dirty();
  var m = /(?:^#|&)t=([0-9.eE+-]+)/.exec(window.location.hash);
  if (m) {{
    seek(parseFloat(m[1]));
  }} else {{
    // two frames: the first draws the scene at t = 0, the clock starts after it
    window.requestAnimationFrame(function () {{
      window.requestAnimationFrame(function () {{ setPlaying(true); }});
    }});
  }}
  window.requestAnimationFrame(tick);
}})();
</script>
</body>
</html>
"""


def _failure_note(result: SimulationResult) -> str:
    """How and when a run failed, for its legend row ("" for a run that did not)."""
    failure = result.meta.get("failure")
    if isinstance(failure, dict) and failure.get("kind"):
        at = failure.get("time")
        when = f" at {at:.3g} s" if isinstance(at, (int, float)) else ""
        return html_lib.escape(f"{failure['kind']}{when}")
    if not result.success:
        return html_lib.escape(f"stopped at {float(result.t[-1]):.3g} s" if result.t.size else "failed")
    return ""


def _legend(playback: Playback) -> str:
    """The legend's HTML: a row per run (a checkbox that shows or hides it,
    its colour, its name), the reference's dashes, the robot and duration."""
    rows = []
    for i, label in enumerate(playback.labels):
        name = html_lib.escape(label, quote=True)
        note = "robot in its own colours" if i == 0 else "ghost robot"
        failed = _failure_note(playback.runs[i].result)
        if failed:
            note = f"{note}; {failed}"
        rows.append(
            f'<label><input type="checkbox" checked data-run="{name}">'
            f'<span class="dsc-swatch" style="background:#{run_color(i):06x}"></span>{name}'
            f' <span class="dsc-note">({note})</span></label>'
        )
    rows.append(
        '<div><span class="dsc-swatch dsc-dashed"></span>reference tool paths (actual: solid, run colour)</div>'
    )
    rows.append(
        f'<div class="dsc-note">{html_lib.escape(playback.runs[0].robot.name)} &middot; {playback.duration:.3g} s</div>'
    )
    return "\n".join(rows)


def page_html(
    playback: Playback,
    commands: list[bytes],
    payloads: list[list[bytes]],
    *,
    root: Sequence[str],
    title: str | None,
    loop: bool = False,
) -> str:
    """The page of ``playback``'s recorded ``commands`` (drawn under scene path
    ``root``), its ``payloads`` shared (:func:`share_payloads`)."""
    names = ", ".join(playback.labels)
    robot = playback.runs[0].robot.name
    title = title or f"{names} - {robot} playback"
    facts = {
        "runs": playback.labels,
        "colors": [f"#{run_color(i):06x}" for i in range(len(playback.labels))],
        "root": list(root),
        "duration": playback.duration,
        "loop": bool(loop),
        "fps": playback.fps,
        "frames": playback.frame_count,
        "camera": {k: to_three(v) for k, v in playback.camera().items()},  # three.js axes (y up)
    }
    shared, pieces = share_payloads(commands, payloads)

    def b64(data: bytes) -> str:
        return f'"{base64.b64encode(data).decode("ascii")}"'

    return _PAGE.format(
        title=html_lib.escape(title),
        legend=_legend(playback),
        reference=REFERENCE_COLOR,
        duration=repr(playback.duration),
        viewer_js=_viewer_js(),
        shared=",\n".join(f"    {b64(p)}" for p in shared),
        commands=",\n".join(f"    [{', '.join(str(p) if isinstance(p, int) else b64(p) for p in c)}]" for c in pieces),
        facts=json.dumps(facts),
    )
