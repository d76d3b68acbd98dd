"""dsc_framework: model-based robot control on Pinocchio.

Reproduces "Trajectory Tracking Control Design for Dual-Arm Robots Using
Dynamic Surface Controller" (DSC vs sliding mode control on a planar 4-DOF
dual-arm robot carrying a load by friction) and generalises it to any URDF.
"""

from .errors import (
    ConfigError,
    DSCError,
    FrameNotFound,
    IKError,
    InputError,
    JointNotFound,
    ModelError,
    NameNotFound,
    SimulationDiverged,
    URDFNotFound,
)
from .model.description import PAPER_ROBOT, urdf_path
from .model.robot import RobotModel

#: The one source of the version: pyproject.toml reads it (``[tool.hatch.version]``), and
#: CHANGELOG.md's top entry names it (tests/test_docs.py).
__version__ = "0.4.0"

__all__ = [
    "PAPER_ROBOT",
    "ConfigError",
    "DSCError",
    "FrameNotFound",
    "IKError",
    "InputError",
    "JointNotFound",
    "ModelError",
    "NameNotFound",
    "RobotModel",
    "SimulationDiverged",
    "URDFNotFound",
    "urdf_path",
]
