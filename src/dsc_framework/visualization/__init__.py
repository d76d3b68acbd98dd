"""Meshcat playback of saved runs: a self-contained HTML page and a live viewer.

This subpackage is the only part of the package that imports meshcat (lazily,
in :mod:`.backend`). It draws, for every run:

* the robot's **visual** geometry, read by Pinocchio from the URDF text the
  run carries (``result.meta["robot"]["urdf"]``): boxes, cylinders, spheres,
  capsules, cones, ellipsoids and mesh files, in the URDF's material colours.
  COLLADA (.dae) files are read here, in their own materials' colours when the
  URDF gives the visual none; other formats (STL, OBJ, ...) through the
  triangles Coal loaded. Meshes are sent as compact three.js buffers (int16
  positions, int8 normals with sharp edges kept, 16-bit indices), and the HTML
  page stores each distinct buffer once, however many runs (or arms of a
  composed robot) use it;
* the second and later runs' robots as ghosts in their run's colour (see
  :mod:`.style`);
* the actual tool-frame paths (solid lines, in the run's colour) and their
  references (dashed);
* the load as a box of its real size (``meta["load"]["size"]``) at
  ``load_position``: solid while ``grasp_active``, a faint ghost otherwise;
* a meshcat animation of the motion at its true time scale, sampled at
  ``fps`` frames per second of motion time (:func:`frame_samples`);
* a camera that frames the whole scene over the whole motion
  (:meth:`Playback.bounds`, :func:`frame_box`): a 3/4 view, z up (a planar
  robot is seen from above, tilted). The live viewer's camera keeps looking
  at the world origin (meshcat's orbit controls cannot be re-aimed through
  its protocol) from where it sees the whole scene.

Two outputs share the same scene (:class:`Playback`):

* :func:`export_html` writes one HTML file with meshcat's viewer JavaScript
  inlined and the scene embedded. No meshcat server is started for it: the
  scene commands are recorded in-process (the same msgpack bytes meshcat's
  server would store) and the page is assembled from meshcat's bundled
  ``main.min.js``, so no process or port is ever left behind. The page plays
  the motion from t = 0 once its scene is drawn; ``page.html#t=1.5`` opens it
  paused at 1.5 s. It shows the motion time ("t = 1.50 s of 4.00 s"), a
  play/pause button (or the space bar) and a scrubber, and a legend with a
  row per run: a checkbox that shows or hides the run, a swatch of the run's
  colour (its tool paths; its ghost robot for the second and later runs) and
  its name. ``window.dscPlayback`` has ``seek(t)``, ``play()``, ``pause()``,
  ``time()`` and the page's ``facts``.
* :class:`LivePlayer` / :func:`play` start (or connect to) a meshcat server
  on localhost and play one or several runs in the browser; extra runs are
  drawn as ghosts, each under its run's name. Its time and scrubber
  are meshcat's own (the viewer's "Open Controls" panel, "Animations").

Remote resources: the bundled ``main.min.js`` (meshcat 0.3.2) contains two
URL-like strings, neither fetched: ``http://www.w3.org/1999/xhtml`` (four
times, the XML namespace argument of ``document.createElementNS``) and
``ws://${location.host}`` (the default address of ``Viewer.connect()``, which
the exported page never calls). The page has no ``<script src>``, ``<link
href>`` or any other reference that loads a URL.

The package's modules, from the bottom up:

* :mod:`.backend` - meshcat, imported lazily (the package's only import of it);
* :mod:`.frames` - animation frame times and samples (:func:`frame_times`,
  :func:`frame_samples`);
* :mod:`.inputs` - the runs and URDFs given (:func:`check_robot_matches`);
* :mod:`.style` - colours, opacities and materials;
* :mod:`.meshes` - the compact mesh encoding;
* :mod:`.collada` - the COLLADA reader;
* :mod:`.geometry` - a robot's URDF visuals as meshcat shapes;
* :mod:`.paths` - tool paths as line segments;
* :mod:`.camera` - camera framing (:func:`frame_box`);
* :mod:`.recording` - in-process recording of meshcat commands, shared binary pieces;
* :mod:`.page` - the self-contained HTML page;
* :mod:`.scene` - :class:`Playback`;
* :mod:`.export` - :func:`export_html`;
* :mod:`.server` - the meshcat server process;
* :mod:`.live` - :class:`LivePlayer`, :func:`play`, :func:`stop_all`.
"""

from ..errors import ViewerError
from .camera import frame_box
from .export import export_html
from .frames import DEFAULT_FPS, frame_samples, frame_times
from .inputs import check_robot_matches
from .live import LivePlayer, play, stop_all
from .scene import Playback

__all__ = [
    "DEFAULT_FPS",
    "LivePlayer",
    "Playback",
    "ViewerError",
    "check_robot_matches",
    "export_html",
    "frame_box",
    "frame_samples",
    "frame_times",
    "play",
    "stop_all",
]
