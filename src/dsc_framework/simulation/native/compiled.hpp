// Calls of Pinocchio's algorithms routed to the ones the pin wheel ships
// compiled (libpinocchio_default, PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION),
// so that a translation unit of the native engine does not instantiate them
// again from the headers (dsc_framework.simulation.native).
//
// Most of Pinocchio's algorithms already reach the library from a plain
// Eigen::VectorXd: their public templates pass Eigen::Ref<const VectorXd> to
// the compiled implementation. computeMinverse(model, data, q) does not: the
// library has only computeMinverse(model, data), the version that follows an
// ABA pass, and the three-argument template instantiates the inverse-inertia
// passes over every joint type (with the code-generated inverses of 5x5 to
// 12x12 blocks): 100 s of the compile and 2 GB of its memory. The overload
// below is an exact match for a VectorXd q, so a call such as contact.hpp's
// picks it: the compiled ABA in the world convention (zero velocity and
// torque), which leaves what the compiled computeMinverse(model, data) needs,
// then that. Same matrix (upper triangle, as the three-argument version fills)
// to round-off; plant.cpp's RK4 plant has used the same pair since it was
// written, and tests/simulation/test_native_contact.py compares the contact
// plant with the Python engine's (pin.computeMinverse(model, data, q)).
// Our design choice: the compile's cost, against one more ABA pass per step.
#pragma once

#include <pinocchio/algorithm/aba.hpp>

namespace pinocchio {

inline const DataTpl<double, 0, JointCollectionDefaultTpl>::RowMatrixXs &computeMinverse(
    const ModelTpl<double, 0, JointCollectionDefaultTpl> &model, DataTpl<double, 0, JointCollectionDefaultTpl> &data,
    const Eigen::VectorXd &q) {
  using CRef = Eigen::Ref<const Eigen::VectorXd>;
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(model.nv);
  aba(model, data, CRef(q), CRef(zero), CRef(zero), Convention::WORLD);
  return computeMinverse(model, data);
}

}  // namespace pinocchio
