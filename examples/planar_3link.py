"""The 6-DOF planar dual arm (three links per arm) carrying the load:
``examples/planar_3link.toml`` run headless, one line per controller.

    python examples/planar_3link.py [--duration S] [--out DIR]
"""

from pathlib import Path

from headless import main

if __name__ == "__main__":
    raise SystemExit(main(Path(__file__).with_suffix(".toml"), description=__doc__))
