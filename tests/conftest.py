"""Shared fixtures: the paper's robot and small inline URDFs of other kinds.

* ``paper_robot``: the shipped ``paper_dual_arm.urdf`` (joint axes z, G = 0).
* ``planar_arm``: a 2-link arm whose joint axes are y, so gravity (-z) acts in
  its plane and G(q) != 0; joint damping and a tool frame.
* ``spatial_arm``: a 3-DOF spatial arm whose first joint is continuous
  (Pinocchio stores it as (cos, sin): nq = 4, nv = 3), with off-diagonal
  inertia tensors and offset centres of mass.
* ``floating_robot``: the spatial arm on a free-flyer root joint
  (``pin.JointModelFreeFlyer()``): nq = 7 + 4, nv = 6 + 3.
* ``any_robot``: each of the four in turn.
* ``native_build``: the compiled plant step, built once per test run (the 20-70 s
  compile is charged to this fixture's set-up, not to a test), or None with
  the reason when it cannot be built here (e.g. no ``g++``);
  ``native_module``: the same, skipping the test when there is none.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from urdfs import MASSLESS_LINK_URDF, PLANAR_2LINK_URDF, SPATIAL_3DOF_URDF

from dsc_framework import RobotModel, urdf_path
from dsc_framework.simulation import native


@pytest.fixture
def paper_robot() -> RobotModel:
    return RobotModel.from_urdf(urdf_path())


@pytest.fixture
def planar_arm() -> RobotModel:
    return RobotModel.from_urdf(PLANAR_2LINK_URDF)


@pytest.fixture
def spatial_arm() -> RobotModel:
    return RobotModel.from_urdf(SPATIAL_3DOF_URDF)


@pytest.fixture
def floating_robot() -> RobotModel:
    return RobotModel.from_urdf(SPATIAL_3DOF_URDF, root_joint=pin.JointModelFreeFlyer())


@pytest.fixture
def massless_link_urdf() -> str:
    return MASSLESS_LINK_URDF


@pytest.fixture(params=["paper_robot", "planar_arm", "spatial_arm", "floating_robot"])
def any_robot(request: pytest.FixtureRequest) -> RobotModel:
    return request.getfixturevalue(request.param)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240607)


@pytest.fixture(scope="session")
def native_build() -> tuple[object | None, str]:
    """(the compiled module, "") or (None, why it cannot be built here)."""
    try:
        return native.load(), ""
    except native.NativeUnavailable as exc:
        return None, str(exc)


@pytest.fixture
def native_module(native_build: tuple[object | None, str]) -> object:
    module, reason = native_build
    if module is None:
        pytest.skip(f"the native engine is not available here: {reason}")
    return module
