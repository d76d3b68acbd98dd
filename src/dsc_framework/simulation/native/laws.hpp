// The laws of the native engine, each written once (dsc_framework.simulation.native):
//   * forces_of: the grasp forces of eq. 3-7 (FrictionGrasp.forces);
//   * solve_coupled: the "actual" load relation in closed form (FrictionGrasp.solve_coupled);
//   * inverse_dynamics: the controllers' shared inverse dynamics (control/base.py),
//     tau = RNEA(q, v, a_des) + B v - sum J^T F_hat (eq. 8 solved for u, erratum E4 of docs/paper.md).
// Plain C++ on Eigen and Pinocchio; plant.cpp binds them to Python and
// builds eq. 8 and the RK4 step on them. A grasp failure is thrown as a
// GraspFailure and returned to Python as a status code.
#pragma once

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <algorithm>
#include <cmath>

namespace dsc {

using Vec = Eigen::VectorXd;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
// Arguments typed as Pinocchio's explicit instantiations take them (the
// library's compiled algorithms are called, nothing is re-instantiated here).
using CRef = Eigen::Ref<const Eigen::VectorXd>;
using Matrix6x = pinocchio::Data::Matrix6x;

// The status codes of a step (dsc_framework.simulation.stepper.StepCode).
enum Status { STATUS_OK = 0, STATUS_GRASP_UNBOUNDED = 1, STATUS_GRASP_SINGULAR = 2 };

// A grasp failure inside a step; caught where a status is returned.
struct GraspFailure {
  int code;
  double loop_gain;
};

// The grasp's constants (dsc_framework.physics.grasp.GraspLaw).
struct GraspLaw {
  double mass = 1, mu = 1, c = 0;  // c: the squeeze constant s / (2 mu_squeeze), eq. 4-5
  Vec3 n = Vec3::UnitX(), g = Vec3::Zero();
};

// The grasp forces of one load acceleration.
struct Forces {
  Vec3 a = Vec3::Zero();  // the load acceleration they belong to [m/s^2]
  Vec3 tip1 = Vec3::Zero(), tip2 = Vec3::Zero();  // force the load applies to tip 1 and tip 2 [N], world axes
  double N1 = 0, N2 = 0, use1 = 0, use2 = 0;
};

// FrictionGrasp.forces: eq. 3 (f = m (a - g)), eq. 4-7 (the squeeze).
inline Forces forces_of(const GraspLaw &law, const Vec3 &a) {
  Forces out;
  out.a = a;
  const Vec3 f = law.mass * (a - law.g);
  const double f_n = law.n.dot(f);
  const Vec3 half_t = 0.5 * (f - f_n * law.n);
  const double half = std::sqrt(half_t.dot(half_t));
  const double n_min = 2.0 * law.c * half;
  out.N1 = n_min + std::max(0.0, -f_n);
  out.N2 = n_min + std::max(0.0, f_n);
  out.tip1 = out.N1 * law.n - half_t;
  out.tip2 = -out.N2 * law.n - half_t;
  out.use1 = half == 0 ? 0.0 : half / (law.mu * out.N1);
  out.use2 = half == 0 ? 0.0 : half / (law.mu * out.N2);
  return out;
}

// FrictionGrasp.solve_coupled: a = a0 + G1 t1(a) + G2 t2(a), on each branch
// of sign(f_n) a quadratic in the squeeze N (see its docstring).
inline Forces solve_coupled(const GraspLaw &law, const Vec3 &a0, const Mat3 &G1, const Mat3 &G2, double first) {
  const double m = law.mass, c = law.c;
  const Vec3 &n = law.n, &g = law.g;
  const Vec3 G1n = G1 * n, G2n = G2 * n;
  const Mat3 GP = -0.5 * m * ((G1 + G2) - (G1n + G2n) * n.transpose());
  const Vec3 dn = G1n - G2n;
  double best_violation = -1.0;
  Vec3 best = Vec3::Zero();
  for (double sign : {first, -first}) {
    const Vec3 &Gkn = sign > 0 ? G2n : G1n;
    const Mat3 GL = GP - m * Gkn * n.transpose();
    const Mat3 A = Mat3::Identity() - GL;
    const Vec3 rhs = a0 - GL * g;
    const double det = A.determinant();
    if (det == 0.0 || !std::isfinite(det)) throw GraspFailure{STATUS_GRASP_SINGULAR, 0.0};
    const Mat3 inv = A.inverse();
    const Vec3 alpha = inv * rhs, beta = inv * dn;
    const Vec3 d = alpha - g;
    const double dn_ = d.dot(n), bn = beta.dot(n);
    const Vec3 u = m * (d - dn_ * n), w = m * (beta - bn * n);
    const double qa = 1.0 - c * c * w.squaredNorm();
    const double qb = -2.0 * c * c * u.dot(w);
    const double qc = -c * c * u.squaredNorm();
    if (qa <= 0.0) throw GraspFailure{STATUS_GRASP_UNBOUNDED, std::sqrt(1.0 - qa)};
    const double N = (-qb + std::sqrt(std::max(qb * qb - 4.0 * qa * qc, 0.0))) / (2.0 * qa);
    const Vec3 a = alpha + beta * N;
    const double f_n = m * (dn_ + bn * N);
    const double violation = std::max(0.0, -sign * f_n);
    if (violation == 0.0) return forces_of(law, a);
    if (best_violation < 0 || violation < best_violation) {
      best_violation = violation;
      best = a;
    }
  }
  return forces_of(law, best);
}

// RobotModel.inverse_dynamics_unchecked with the expected load forces:
// out = RNEA(q, v, a) + B v - J_1^T F_hat_1 - J_2^T F_hat_2 (hat: 6 numbers, or null when not held).
inline void inverse_dynamics(const pinocchio::Model &model, pinocchio::Data &data, const Vec &damping, const CRef &q,
                      const CRef &v, const CRef &a, const pinocchio::FrameIndex *frames, const double *hat,
                      Matrix6x &J6, Eigen::Ref<Vec> out) {
  out = pinocchio::rnea(model, data, q, v, a);
  out += damping.cwiseProduct(v);
  if (hat == nullptr) return;
  pinocchio::computeJointJacobians(model, data, q);
  for (int i = 0; i < 2; ++i) {
    J6.setZero();
    pinocchio::getFrameJacobian(model, data, frames[i], pinocchio::LOCAL_WORLD_ALIGNED, J6);
    out.noalias() -= J6.topRows<3>().transpose() * Eigen::Map<const Vec3>(hat + 3 * i);
  }
}

}  // namespace dsc
