"""Inverse kinematics on Pinocchio: analytic for planar 2-link chains
(:mod:`.analytic`), damped least squares for any model (:mod:`.dls`). Failures
raise :class:`~dsc_framework.errors.IKError` carrying the frame, target,
residual and reason."""

from .analytic import TwoLinkIK
from .dls import DampedLeastSquaresIK, chain_reach

__all__ = ["DampedLeastSquaresIK", "TwoLinkIK", "chain_reach"]
