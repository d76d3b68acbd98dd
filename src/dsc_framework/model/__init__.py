"""Robot models: URDF in, Pinocchio model out.

* :mod:`.robot` — :class:`RobotModel` (M, C, g, Jacobians, dynamics with
  wrenches at named frames);
* :mod:`.description` — the paper's robot generated from its parameters;
* :mod:`.robots` — robot specs (shipped names, ``example-robot-data:NAME``, paths);
* :mod:`.compose` — two arm URDFs into one dual arm;
* :mod:`.reduce` — locked joints;
* :mod:`.frame_names` — frames that share a name (a joint and a link alike).
"""

from .description import PAPER_ROBOT, urdf_path
from .robot import RobotModel, Wrenches

__all__ = ["PAPER_ROBOT", "RobotModel", "Wrenches", "urdf_path"]
