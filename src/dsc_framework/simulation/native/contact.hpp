// The contact plant of the native engine: the C++ twin of
// dsc_framework.physics.contact.ContactPlant (the load a free-floating box held
// by two frictional soft-finger contacts), the same formulas in the same order:
//   * the robot part obeys eq. 8, M q'' + C q' + G + B q' = u + J^T F - W, with
//     J^T F the contacts' impulses (velocity-level time stepping, semi-implicit Euler);
//   * each contact: a PointContactConstraintModel (Coulomb cone, mu) from the box's
//     face to the tip, its anchor kept while it sticks, plus a patch of points on a
//     circle that carry the relative spin about the face normal (torsional friction);
//   * the impulses from Pinocchio's ADMM solver (solve_ncp: the exact Coulomb
//     problem) on a DelassusOperatorDense, warm-started, with PGS as the fallback
//     (dsc_framework.physics.impulses.ImpulseSolver);
//   * drift: a gap phi > 0 enters as phi / h, a penetration and a sticking tip's
//     tangential offset as baumgarte * error / h, at most correction_speed;
//   * the support: until it lets go, four practically frictionless unilateral
//     point contacts from a fixed plane (the box's bottom face at rest) to the
//     corners of the bottom face, in the same problem as the tips' contacts; it
//     lets go when the tips' cones can carry the weight, when the box is off it,
//     or at the latest release_window after the grasp start.
// The model choices are the project's (docs/contact.md). Plain C++ on Pinocchio's
// constraint API; contact_step.cpp compiles it, contact_plant.cpp binds it to Python.
#pragma once

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/delassus-operator.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/solvers/admm-solver.hpp>
#include <pinocchio/algorithm/solvers/pgs-solver.hpp>
#include <pinocchio/constraints.hpp>

#include "compiled.hpp"  // before any call: computeMinverse(model, data, q) by the compiled ABA
#include "contact_types.hpp"  // its constants and outputs
#include "laws.hpp"
#include "solvers.hpp"  // the solvers compiled in their own units

#include <array>
#include <cmath>
#include <map>
#include <memory>
#include <type_traits>
#include <utility>
#include <vector>

namespace dsc {

using Mat = Eigen::MatrixXd;
static_assert(std::is_same<JointIndex, pinocchio::JointIndex>::value && std::is_same<FrameIndex, pinocchio::FrameIndex>::value,
              "contact_types.hpp's indices are Pinocchio's");

class ContactStep {
 public:
  using PointContact = pinocchio::PointContactConstraintModel;
  using PointData = pinocchio::PointContactConstraintData;
  using Models = std::vector<PointContact, Eigen::aligned_allocator<PointContact>>;
  using Datas = std::vector<PointData, Eigen::aligned_allocator<PointData>>;

  ContactStep(const pinocchio::Model &model, ContactConstants constants)
      : model_(model), data_(model_), k_(std::move(constants)) {
    const int nv = model_.nv;
    for (int i = 0; i < 2; ++i) {
      centres_.emplace_back(model_, k_.box_joint, pinocchio::SE3(k_.face_R[i], Vec3::Zero()), k_.tip_joints[i],
                            pinocchio::SE3::Identity());
      centres_.back().setFriction(k_.mu);
    }
    for (int i = 0; i < 2; ++i) centre_datas_.emplace_back(centres_[i]);
    for (const Vec3 &corner : k_.support_points) {
      support_.emplace_back(model_, 0, pinocchio::SE3::Identity(), k_.box_joint, pinocchio::SE3(Mat3::Identity(), corner));
      support_.back().setFriction(k_.support_mu);
    }
    for (std::size_t j = 0; j < support_.size(); ++j) support_datas_.emplace_back(support_[j]);
    Js_.setZero(3 * static_cast<int>(support_.size()), nv);
    q_.setZero(model_.nq);
    v_.setZero(nv);
    Minv_.setZero(nv, nv);
    tau_.setZero(nv);
    v_free_.setZero(nv);
    Jw_.setZero(6, nv);
    Jb_.setZero(6, nv);
    dq_.setZero(nv);
    qn_.setZero(model_.nq);
    reset(q_, v_);
  }

  const Vec &q() const { return q_; }
  const Vec &v() const { return v_; }
  bool supported() const { return supported_; }
  const pinocchio::Model &model() const { return model_; }
  pinocchio::Data &data() { return data_; }
  const ContactConstants &constants() const { return k_; }

  // ContactPlant.reset (the box's pose already in q): at rest on its support
  // (ContactPlant._place_support: the plane through its bottom face), no
  // anchors, no warm start, fresh solvers.
  template <typename Q, typename V>
  void reset(const Q &q, const V &v) {
    q_ = q;
    v_ = v;
    supported_ = true;
    rest_p_ = q_.template segment<3>(k_.nq_robot);
    rest_R_ = box_rotation();
    plane_ = rest_p_ - 0.5 * k_.size[2] * rest_R_.col(2);
    for (auto &sc : support_) sc.joint1_placement.rotation() = rest_R_;
    has_anchor_ = {false, false};
    guess_key_ = -1;
    guess_.resize(0);
    streak_ = 0;
    admm_.clear();
    pgs_.clear();
  }

  // ContactPlant.advance: n steps from t0 with the robot torque u held and the
  // disturbance W (n x nv_robot, each step's start) subtracted. Throws
  // ContactUnconverged after max_unconverged failed solves in a row.
  void period(double t0, int n, const double *u, const double *W, SolveStats &stats, StepOutputs &out) {
    const int nvr = k_.nv_robot;
    for (int j = 0; j < n; ++j) {
      const double t = t0 + j * k_.step;
      tau_.setZero();
      tau_.head(nvr) = Eigen::Map<const Vec>(u, nvr) - Eigen::Map<const Vec>(W + static_cast<std::ptrdiff_t>(j) * nvr, nvr);
      substep(t, stats, out);
    }
  }

  // The box's linear and angular velocity, world axes (ContactPlant.load_twist).
  Eigen::Matrix<double, 6, 1> load_twist() const {
    const Mat3 R = box_rotation();
    Eigen::Matrix<double, 6, 1> tw;
    tw << R * v_.segment<3>(k_.nv_robot), R * v_.segment<3>(k_.nv_robot + 3);
    return tw;
  }

  Mat3 box_rotation() const {
    const int o = k_.nq_robot + 3;
    return Eigen::Quaterniond(q_[o + 3], q_[o], q_[o + 1], q_[o + 2]).toRotationMatrix();
  }

 private:
  // ContactPlant._contact_error: place contact i's centre point and compute its
  // constraint; the tip's position from its anchor in face axes (z: the gap), or false when lost.
  bool contact_error(int i, const Mat3 &R_box, const Vec3 &p_box, Vec3 &err) {
    const Vec3 p = data_.oMf[k_.tip_frames[i]].translation();
    const Vec3 pb = R_box.transpose() * (p - p_box);
    const double sign = i == 0 ? 1.0 : -1.0;
    if (std::abs(pb[1]) > 0.5 * k_.size[1] || std::abs(pb[2]) > 0.5 * k_.size[2] || sign * pb[0] < 0) {
      has_anchor_[i] = false;
      return false;
    }
    if (!has_anchor_[i]) {
      anchor_[i] = pb.tail<2>();
      has_anchor_[i] = true;
    }
    const Vec3 box_point(sign * 0.5 * k_.size[0], anchor_[i][0], anchor_[i][1]);
    const pinocchio::SE3 &oMj = data_.oMi[k_.tip_joints[i]];
    const Mat3 &Rj = oMj.rotation();
    PointContact &pc = centres_[i];
    pc.joint1_placement.translation() = box_point;
    pc.joint2_placement.translation() = Rj.transpose() * (p - oMj.translation());
    pc.joint2_placement.rotation() = Rj.transpose() * R_box * k_.face_R[i];
    pc.calc(model_, data_, centre_datas_[i]);
    err = k_.face_R[i].transpose() * (pb - box_point);
    return true;
  }

  // ContactPlant._patch_jacobian: 3 rows (face x, y, normal) per patch point of
  // the active contacts, into J_'s first rows (sized by the caller).
  void patch_jacobian(const std::vector<int> &active, const Mat3 &R_box) {
    const int P = static_cast<int>(k_.offsets.size());
    active_models_.clear();
    active_datas_.clear();
    for (int i : active) {
      active_models_.push_back(centres_[i]);
      active_datas_.push_back(centre_datas_[i]);
    }
    Jc_.setZero(3 * static_cast<int>(active.size()), model_.nv);
    pinocchio::getConstraintsJacobian(model_, data_, active_models_, active_datas_, Jc_);
    Jb_.setZero();
    pinocchio::getJointJacobian(model_, data_, k_.box_joint, pinocchio::WORLD, Jb_);
    for (std::size_t j = 0; j < active.size(); ++j) {
      const int i = active[j];
      const Vec3 n = R_box * k_.face_R[i].col(2);
      Jw_.setZero();
      pinocchio::getJointJacobian(model_, data_, k_.tip_joints[i], pinocchio::WORLD, Jw_);
      const Eigen::RowVectorXd spin = n.transpose() * (Jw_.bottomRows<3>() - Jb_.bottomRows<3>());
      for (int p = 0; p < P; ++p) {
        auto block = J_.middleRows(3 * (static_cast<int>(j) * P + p), 3);
        block = Jc_.middleRows(3 * static_cast<int>(j), 3);
        block.row(0) -= k_.offsets[p][1] * spin;  // (spin n) x o = spin (-o_y, o_x, 0)
        block.row(1) += k_.offsets[p][0] * spin;
      }
    }
  }

  // ContactPlant._support_errors: place the support's points under the box's
  // corners and compute them; each corner's gap above the plane into support_gaps_.
  void support_errors(const Mat3 &R_box, const Vec3 &p_box) {
    const Vec3 up = rest_R_.col(2);
    support_gaps_.resize(support_.size());
    for (std::size_t j = 0; j < support_.size(); ++j) {
      const Vec3 p = p_box + R_box * k_.support_points[j];
      const double gap = up.dot(p - plane_);
      support_[j].joint1_placement.translation() = p - gap * up;  // the corner's foot on the plane
      support_[j].joint2_placement.rotation() = R_box.transpose() * rest_R_;
      support_[j].calc(model_, data_, support_datas_[j]);
      support_gaps_[j] = gap;
    }
  }

  // ContactPlant._off_support: the box's centre has left its bottom face's footprint at rest.
  bool off_support(const Vec3 &p_box) const {
    const Vec3 d = p_box - rest_p_;
    return std::abs(d.dot(rest_R_.col(0))) > 0.5 * k_.size[0] || std::abs(d.dot(rest_R_.col(1))) > 0.5 * k_.size[1];
  }

  // ImpulseSolver.solve: the first solver warm-started from the last impulses of
  // the same active set, the other one from its iterate when it fails.
  void solve(double t, const Mat &G, const Vec &g, const Models &models, const Datas &datas, int key,
             SolveStats &stats) {
    pinocchio::DelassusOperatorDense delassus(G);
    const int size = static_cast<int>(g.size());
    bool have_guess = guess_key_ == key && guess_.size() == size;
    bool ok = false;
    double residual = 0.0;
    for (int name : k_.solvers) {
      if (name == 0) {
        Admm &s = cached(admm_, size);
        ok = run(*s.solver, s.result, s.settings, delassus, g, models, datas, have_guess, stats, residual);
      } else {
        Pgs &s = cached(pgs_, size);
        ok = run(*s.solver, s.result, s.settings, delassus, g, models, datas, have_guess, stats, residual);
      }
      have_guess = true;
      if (ok) break;
    }
    guess_key_ = key;
    stats.residual = std::max(stats.residual, residual);
    if (ok) {
      streak_ = 0;
      return;
    }
    stats.unconverged += 1;
    streak_ += 1;
    if (streak_ >= k_.max_unconverged) throw ContactUnconverged{t, residual, streak_};
  }

  template <typename Solver, typename Result, typename Settings>
  bool run(Solver &solver, Result &result, const Settings &settings, pinocchio::DelassusOperatorDense &delassus,
           const Vec &g, const Models &models, const Datas &datas, bool have_guess, SolveStats &stats,
           double &residual) {
    if (have_guess) {
      result.setConstraintImpulseGuess(guess_);
    } else {
      result.clearConstraintImpulseGuess();
    }
    const bool ok = solver.solve(delassus, g, models, datas, settings, result);
    guess_.resize(g.size());
    result.retrieveConstraintImpulses(guess_);
    stats.iterations = std::max(stats.iterations, static_cast<int>(result.iterations));
    residual = std::max({result.primal_feasibility, result.dual_feasibility, result.complementarity});
    return ok;
  }

  void configure(pinocchio::ADMMSolverSettings &s) const {
    configure_common(s);
    s.warmstart_rho_with_previous_result = true;  // and the proximal parameter rho (ImpulseSolver._settings)
  }
  void configure(pinocchio::PGSSolverSettings &s) const { configure_common(s); }

  template <typename Settings>
  void configure_common(Settings &s) const {
    s.solve_ncp = true;  // the exact Coulomb problem
    s.max_iterations = static_cast<std::size_t>(k_.max_iterations);
    s.absolute_feasibility_tol = k_.tolerance;
    s.relative_feasibility_tol = k_.tolerance;
    s.absolute_complementarity_tol = k_.tolerance;
    s.relative_complementarity_tol = k_.tolerance;
  }

  struct Admm {
    std::unique_ptr<pinocchio::ADMMConstraintSolver> solver;
    pinocchio::ADMMSolverResult result;
    pinocchio::ADMMSolverSettings settings;
  };
  struct Pgs {
    std::unique_ptr<pinocchio::PGSConstraintSolver> solver;
    pinocchio::PGSSolverResult result;
    pinocchio::PGSSolverSettings settings;
  };

  // The solver, its result and settings for a problem of `size` rows (made once per reset).
  template <typename Entry>
  Entry &cached(std::map<int, std::unique_ptr<Entry>> &made, int size) {
    auto it = made.find(size);
    if (it == made.end()) {
      it = made.emplace(size, std::make_unique<Entry>()).first;
      using Solver = typename decltype(it->second->solver)::element_type;
      it->second->solver = std::make_unique<Solver>(static_cast<std::size_t>(size));
      configure(it->second->settings);
    }
    return *it->second;
  }

  // ContactPlant._substep: one velocity-level step of size h at time t, with tau_ the robot's net torque.
  void substep(double t, SolveStats &stats, StepOutputs &out) {
    const double h = k_.step;
    pinocchio::computeJointJacobians(model_, data_, q_);
    pinocchio::updateFramePlacements(model_, data_);
    pinocchio::computeMinverse(model_, data_, q_);
    Minv_ = data_.Minv;
    Minv_.triangularView<Eigen::StrictlyLower>() = Minv_.transpose().triangularView<Eigen::StrictlyLower>();
    tau_ -= k_.damping.cwiseProduct(v_);  // B v, applied here (eq. 8)
    tau_ -= pinocchio::nonLinearEffects(model_, data_, q_, v_);
    v_free_ = v_ + h * (Minv_ * tau_);
    const Mat3 R_box = data_.oMi[k_.box_joint].rotation();
    const Vec3 p_box = data_.oMi[k_.box_joint].translation();
    std::array<Vec3, 2> errors;
    std::vector<int> active;
    for (int i = 0; i < 2; ++i) {
      out.lost[i] = !contact_error(i, R_box, p_box, errors[i]);
      out.gaps[i] = out.lost[i] ? 0.0 : errors[i][2];
      if (!out.lost[i]) active.push_back(i);
    }
    out.normal.setZero();
    out.tangential.setZero();
    out.slip.setZero();
    out.sliding = {false, false};
    out.support_force = 0.0;
    Vec &v_next = v_free_;
    if (!active.empty() || supported_) {
      // Rows: the active contacts' patch points, then (while it holds the box) the support's points.
      const int P = static_cast<int>(k_.offsets.size());
      const int S = static_cast<int>(support_.size());
      const int tip_rows = 3 * P * static_cast<int>(active.size());
      const int rows = tip_rows + (supported_ ? 3 * S : 0);
      J_.setZero(rows, model_.nv);
      g_.resize(rows);
      cone_models_.clear();
      cone_datas_.clear();
      // Drift: a gap closes within the step at the latest; a penetration and the
      // tangential error from the anchor lose the fraction baumgarte per step,
      // at most correction_speed (ContactPlant._drift).
      const double vmax = k_.correction_speed;
      auto clipped = [vmax](double x) { return std::min(std::max(x, -vmax), vmax); };
      auto drift = [&](const Vec3 &e) {
        return Vec3(clipped(k_.baumgarte * e[0] / h), clipped(k_.baumgarte * e[1] / h),
                    e[2] > 0 ? e[2] / h : clipped(k_.baumgarte * e[2] / h));
      };
      if (!active.empty()) {
        patch_jacobian(active, R_box);
        for (int i : active)
          for (int p = 0; p < P; ++p) {
            cone_models_.push_back(centres_[i]);
            cone_datas_.push_back(centre_datas_[i]);
          }
        for (std::size_t j = 0; j < active.size(); ++j) {
          const Vec3 corr = drift(errors[active[j]]);
          for (int p = 0; p < P; ++p) g_.segment<3>(3 * (static_cast<int>(j) * P + p)) = corr;
        }
      }
      if (supported_) {
        support_errors(R_box, p_box);
        Js_.setZero();
        pinocchio::getConstraintsJacobian(model_, data_, support_, support_datas_, Js_);
        J_.bottomRows(3 * S) = Js_;
        for (int j = 0; j < S; ++j) {
          cone_models_.push_back(support_[j]);
          cone_datas_.push_back(support_datas_[j]);
          g_.segment<3>(tip_rows + 3 * j) = drift(Vec3(0.0, 0.0, support_gaps_[j]));
        }
      }
      MJt_.noalias() = Minv_ * J_.transpose();
      g_.noalias() += J_ * v_free_;
      G_.noalias() = J_ * MJt_;
      // The active set's key (ImpulseSolver's (*active, supported)).
      const int base = active.size() == 2 ? 2 : (active.empty() ? 3 : active[0]);
      solve(t, G_, g_, cone_models_, cone_datas_, base + (supported_ ? 4 : 0), stats);
      const Vec &lam = guess_;
      v_next.noalias() += MJt_ * lam;
      sigma_.noalias() = J_ * v_next;
      for (std::size_t j = 0; j < active.size(); ++j) {
        const int i = active[j];
        double nz = 0.0;
        Vec2 ft = Vec2::Zero();
        double speed_max = 0.0;
        bool sliding = false;
        for (int p = 0; p < P; ++p) {
          const int r = 3 * (static_cast<int>(j) * P + p);
          nz += lam[r + 2];
          ft -= lam.segment<2>(r);
          const double speed = sigma_.segment<2>(r).norm();
          speed_max = std::max(speed_max, speed);
          const bool edge = lam.segment<2>(r).norm() >= k_.cone_edge * k_.mu * lam[r + 2];
          sliding = sliding || (speed > k_.stick_speed && edge && lam[r + 2] > 0);
        }
        // The impulse acts on the tip (body 2); the box gets its opposite.
        out.normal[i] = nz / h;
        out.tangential.row(i) = (R_box * (k_.face_R[i].leftCols<2>() * (ft / h))).transpose();
        out.slip[i] = speed_max;
        out.sliding[i] = sliding;
      }
      if (supported_) {  // the support's impulses act on the box (body 2)
        double nz = 0.0;
        for (int j = 0; j < S; ++j) nz += lam[tip_rows + 3 * j + 2];
        out.support_force = nz / h;
      }
    }
    for (int i = 0; i < 2; ++i)  // a contact that does not stick lets go of its anchor
      if (out.sliding[i] || out.normal[i] <= 1e-6) has_anchor_[i] = false;
    v_ = v_next;
    dq_ = h * v_;
    pinocchio::integrate(model_, q_, dq_, qn_);
    q_ = qn_;
    if (supported_ && t >= k_.grasp_start - 1e-12) {
      const bool held = out.normal[0] > 1e-6 && out.normal[1] > 1e-6 &&
                        k_.mu * (out.normal[0] + out.normal[1]) >= k_.carried_weight;
      const bool off = out.support_force <= 1e-6 || off_support(p_box);
      if (held || off || t + h >= k_.grasp_start + k_.release_window - 1e-12) release();
    }
  }

  void release() {
    supported_ = false;
    if (k_.has_twist) {
      const Mat3 R = box_rotation();
      v_.segment<3>(k_.nv_robot) = R.transpose() * k_.initial_twist.head<3>();
      v_.segment<3>(k_.nv_robot + 3) = R.transpose() * k_.initial_twist.tail<3>();
    }
  }

  pinocchio::Model model_;
  pinocchio::Data data_;
  ContactConstants k_;
  Models centres_, active_models_, cone_models_, support_;
  Datas centre_datas_, active_datas_, cone_datas_, support_datas_;
  Vec q_, v_, tau_, v_free_, dq_, qn_, g_, sigma_, guess_, support_gaps_;
  Mat Minv_, Jc_, J_, MJt_, G_, Js_;
  Vec3 rest_p_ = Vec3::Zero(), plane_ = Vec3::Zero();
  Mat3 rest_R_ = Mat3::Identity();
  Matrix6x Jw_, Jb_;
  bool supported_ = true;
  std::array<bool, 2> has_anchor_{{false, false}};
  std::array<Vec2, 2> anchor_;
  int guess_key_ = -1, streak_ = 0;
  std::map<int, std::unique_ptr<Admm>> admm_;
  std::map<int, std::unique_ptr<Pgs>> pgs_;
};

}  // namespace dsc
