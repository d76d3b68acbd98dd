// The joint torque regressor Y(q, v, a) (tau = Y theta) of the pin wheel's
// compiled library, declared here without its definition.
//
// Pinocchio's <pinocchio/algorithm/regressor.hpp> defines
// computeJointTorqueRegressor as an inline template: a unit that includes it
// instantiates the whole visitor over the 25 joint types again, although the
// library exports the instantiation on plain vectors
// (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION), because an inline template is
// instantiated wherever it may be inlined. In the loop unit that was 50 of its
// 80 s and most of its memory. The declaration below is the library's (its
// template parameters, arguments and return type; without the inline, which
// changes nothing in the symbol), and torque_regressor() takes plain vectors
// and calls it with every template argument given, so every call is to the
// instantiation the library exports (an expression argument becomes a vector
// first), never to one it does not (our design choice). A symbol the
// installed library lacks fails the build's import check (Python loads the
// module with RTLD_NOW; the module is linked with -z now for a process that
// asks for lazy binding).
//
// A unit that includes this header must not include regressor.hpp
// (tests/simulation/test_native_cache.py checks the sources).
#pragma once

#include "pinocchio_model.hpp"

namespace pinocchio {

template <typename Scalar, int Options, template <typename, int> class JointCollectionTpl, typename ConfigVectorType,
          typename TangentVectorType1, typename TangentVectorType2>
typename DataTpl<Scalar, Options, JointCollectionTpl>::MatrixXs &computeJointTorqueRegressor(
    const ModelTpl<Scalar, Options, JointCollectionTpl> &model, DataTpl<Scalar, Options, JointCollectionTpl> &data,
    const Eigen::MatrixBase<ConfigVectorType> &q, const Eigen::MatrixBase<TangentVectorType1> &v,
    const Eigen::MatrixBase<TangentVectorType2> &a);

}  // namespace pinocchio

namespace dsc {

// Y(q, v, a), written into data.jointTorqueRegressor (nv x 10 per body) and returned.
inline const Eigen::MatrixXd &torque_regressor(const pinocchio::Model &model, pinocchio::Data &data,
                                               const Eigen::VectorXd &q, const Eigen::VectorXd &v,
                                               const Eigen::VectorXd &a) {
  return pinocchio::computeJointTorqueRegressor<double, 0, pinocchio::JointCollectionDefaultTpl, Eigen::VectorXd,
                                                Eigen::VectorXd, Eigen::VectorXd>(model, data, q, v, a);
}

}  // namespace dsc
