"""The plant's physics besides the robot: the held load and the disturbance.

* :mod:`.grasp` — :class:`FrictionGrasp`, the load between two tool frames;
* :mod:`.disturbance` — the disturbance torques W(t);
* :mod:`.perturb` — perturbed copies of robots and loads (model mismatch).
"""

from .disturbance import Disturbance, make_disturbance
from .grasp import ContactForces, FrictionGrasp

__all__ = ["ContactForces", "Disturbance", "FrictionGrasp", "make_disturbance"]
