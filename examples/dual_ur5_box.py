"""Two UR5 arms composed into one model carry a box by friction:
``examples/dual_ur5_box.toml`` run headless, one line per controller.

    python examples/dual_ur5_box.py [--duration S] [--out DIR]
"""

from pathlib import Path

from headless import main

if __name__ == "__main__":
    raise SystemExit(main(Path(__file__).with_suffix(".toml"), description=__doc__))
