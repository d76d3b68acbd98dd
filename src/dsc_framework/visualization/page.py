"""The self-contained HTML page: meshcat's viewer script inlined, the scene embedded."""

from __future__ import annotations

import base64
import html as html_lib
import json
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ViewerError
from .backend import load_meshcat
from .camera import to_three
from .recording import share_payloads
from .style import PATH_COLORS, REFERENCE_COLOR

if TYPE_CHECKING:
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
#dsc-info {{ position: absolute; left: 8px; top: 6px; font: 13px sans-serif; color: #fff;
  text-shadow: 0 0 3px #000; pointer-events: none; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="dsc-info">{info}</div>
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
  viewer.set_dirty();
  function seek(t) {{ viewer.animator.pause(); viewer.animator.seek(t); }}
  window.dscPlayback = {{ facts: facts, seek: seek, play: function () {{ viewer.animator.play(); }} }};
  var m = /(?:^#|&)t=([0-9.eE+-]+)/.exec(window.location.hash);
  if (m) seek(parseFloat(m[1]));
}})();
</script>
</body>
</html>
"""


def page_html(playback: Playback, commands: list[bytes], payloads: list[list[bytes]], *, title: str | None) -> str:
    names = ", ".join(playback.labels)
    robot = playback.runs[0].robot.name
    title = title or f"{names} - {robot} playback"
    legend = " ".join(
        f'<span style="color:#{PATH_COLORS[i % len(PATH_COLORS)]:06x}">&#9632;</span> {html_lib.escape(label)}'
        + (" (faded)" if i else "")
        for i, label in enumerate(playback.labels)
    )
    info = (
        f"{legend} &middot; {html_lib.escape(robot)} &middot; {playback.duration:.3g} s &middot; "
        f'tool paths: actual solid, <span style="color:#{REFERENCE_COLOR:06x}">reference dashed</span>'
    )
    facts = {
        "runs": playback.labels,
        "duration": playback.duration,
        "fps": playback.fps,
        "frames": playback.frame_count,
        "camera": {k: to_three(v) for k, v in playback.camera().items()},  # three.js axes (y up)
    }
    shared, pieces = share_payloads(commands, payloads)

    def b64(data: bytes) -> str:
        return f'"{base64.b64encode(data).decode("ascii")}"'

    return _PAGE.format(
        title=html_lib.escape(title),
        info=info,
        viewer_js=_viewer_js(),
        shared=",\n".join(f"    {b64(p)}" for p in shared),
        commands=",\n".join(f"    [{', '.join(str(p) if isinstance(p, int) else b64(p) for p in c)}]" for c in pieces),
        facts=json.dumps(facts),
    )
