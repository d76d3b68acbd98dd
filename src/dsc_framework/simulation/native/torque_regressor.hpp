// The joint torque regressor Y(q, v, a) (tau = Y theta) of the pin wheel's
// compiled library, declared here without its definition.
//
// Pinocchio's <pinocchio/algorithm/regressor.hpp> defines
// computeJointTorqueRegressor as an inline template: a unit that includes it
// re-instantiates the whole visitor over the 25 joint types even though the
// library exports the instantiation on plain vectors (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION),
// because an inline template is instantiated wherever it may be inlined. In the
// loop unit that was 50 of its 80 s and most of its memory. This declaration
// is the library's own (its template parameters, arguments and return type),
// so a call on Eigen::VectorXd arguments links to the exported symbol and
// nothing is instantiated (our design choice). The module is linked with
// -z now: if a release stops exporting that symbol, the build's import check
// fails and says so, instead of the first adaptive tick.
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
