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
//     or at the latest release_window after the grasp start;
//   * while both contacts stick (the support gone) a step may be stick_steps
//     steps long (ContactPlant's stick_step); one that ends with a contact not
//     in stick is undone and retaken at the step.
// Where it differs from the Python plant it computes the same numbers to
// round-off, cheaper (our choices): M^-1 from Pinocchio's sparse Cholesky
// factorization of M (crba, whose pass also gives the joint Jacobians, then
// cholesky::decompose) instead of computeMinverse, and the Delassus matrix as
// Y^T D^-1 Y with Y = U^-1 J^T (one triangular solve of J^T along the tree);
// the constraint rows written in place, the solver's cone lists rebuilt only
// when the active set changes, the Delassus operators and solvers kept per size.
// The model choices are the project's (docs/contact.md). Plain C++ on Pinocchio's
// constraint API; contact_step.cpp compiles it, contact_plant.cpp binds it to Python.
#pragma once

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/cholesky.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/delassus-operator.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/solvers/admm-solver.hpp>
#include <pinocchio/algorithm/solvers/pgs-solver.hpp>
#include <pinocchio/constraints.hpp>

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
  using Rows3 = Eigen::Matrix<double, 3, Eigen::Dynamic>;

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
    q_.setZero(model_.nq);
    v_.setZero(nv);
    tau_.setZero(nv);
    v_free_.setZero(nv);
    dv_.setZero(nv);
    Jw_.setZero(6, nv);
    Jb_.setZero(6, nv);
    Jc3_.setZero(3, nv);
    spin_.setZero(nv);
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
    sticking_ = false;
    rest_p_ = q_.template segment<3>(k_.nq_robot);
    rest_R_ = box_rotation();
    plane_ = rest_p_ - 0.5 * k_.size[2] * rest_R_.col(2);
    for (auto &sc : support_) sc.joint1_placement.rotation() = rest_R_;
    has_anchor_ = {false, false};
    guess_key_ = -1;
    cone_key_ = -1;
    guess_.resize(0);
    streak_ = 0;
    admm_.clear();
    pgs_.clear();
  }

  // ContactPlant.advance: n steps from t0 with the robot torque u held and the
  // disturbance W (n x nv_robot, each step's start) subtracted; while both
  // contacts stick (after the support let go), a step of stick_steps steps
  // where the period's steps allow it (ContactPlant.advance's rule). Throws
  // ContactUnconverged after max_unconverged failed solves in a row.
  // A stick step that ends with a contact not in stick is undone (save/restore)
  // and retaken at the step.
  void period(double t0, int n, const double *u, const double *W, SolveStats &stats, StepOutputs &out) {
    const int nvr = k_.nv_robot, r = k_.stick_steps;
    for (int j = 0; j < n;) {
      int m = r > 1 && sticking_ && j % r == 0 && j + r <= n ? r : 1;
      const double t = t0 + j * k_.step;
      auto torque = [&] {  // substep uses tau_ as its workspace: set before each
        tau_.setZero();
        tau_.head(nvr) = Eigen::Map<const Vec>(u, nvr) - Eigen::Map<const Vec>(W + static_cast<std::ptrdiff_t>(j) * nvr, nvr);
      };
      if (m > 1) {
        save(stats);
        torque();
        substep(t, m * k_.step, stats, out);
        stats.steps += 1;
        if (!sticking_) {  // a contact slid, opened or was lost: retake it at the step
          restore(stats);
          stats.retaken += 1;
          m = 1;
        }
      }
      if (m == 1) {
        torque();
        substep(t, k_.step, stats, out);
        stats.steps += 1;
      }
      j += m;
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
  // the active contacts, written into J_'s first rows (zeroed by the caller).
  void patch_jacobian(const int *active, int na, const Mat3 &R_box) {
    const int P = static_cast<int>(k_.offsets.size());
    Jb_.setZero();
    pinocchio::getJointJacobian(model_, data_, k_.box_joint, pinocchio::WORLD, Jb_);
    for (int j = 0; j < na; ++j) {
      const int i = active[j];
      Jc3_.setZero();
      pinocchio::getConstraintJacobian(model_, data_, centres_[i], centre_datas_[i], Jc3_);
      const Vec3 n = R_box * k_.face_R[i].col(2);
      Jw_.setZero();
      pinocchio::getJointJacobian(model_, data_, k_.tip_joints[i], pinocchio::WORLD, Jw_);
      spin_.noalias() = (Jw_.bottomRows<3>() - Jb_.bottomRows<3>()).transpose() * n;
      for (int p = 0; p < P; ++p) {
        auto block = J_.middleRows<3>(3 * (j * P + p));
        block = Jc3_;
        block.row(0) -= k_.offsets[p][1] * spin_.transpose();  // (spin n) x o = spin (-o_y, o_x, 0)
        block.row(1) += k_.offsets[p][0] * spin_.transpose();
      }
    }
  }

  // ContactPlant._support_errors: place the support's points under the box's
  // corners and compute them; each corner's gap above the plane into support_gaps_,
  // its Jacobian into J_'s rows from `first` on.
  void support_errors(const Mat3 &R_box, const Vec3 &p_box, int first) {
    const Vec3 up = rest_R_.col(2);
    support_gaps_.resize(support_.size());
    for (std::size_t j = 0; j < support_.size(); ++j) {
      const Vec3 p = p_box + R_box * k_.support_points[j];
      const double gap = up.dot(p - plane_);
      support_[j].joint1_placement.translation() = p - gap * up;  // the corner's foot on the plane
      support_[j].joint2_placement.rotation() = R_box.transpose() * rest_R_;
      support_[j].calc(model_, data_, support_datas_[j]);
      support_gaps_[j] = gap;
      pinocchio::getConstraintJacobian(model_, data_, support_[j], support_datas_[j],
                                       J_.middleRows<3>(first + 3 * static_cast<int>(j)));
    }
  }

  // ContactPlant._off_support: the box's centre has left its bottom face's footprint at rest.
  bool off_support(const Vec3 &p_box) const {
    const Vec3 d = p_box - rest_p_;
    return std::abs(d.dot(rest_R_.col(0))) > 0.5 * k_.size[0] || std::abs(d.dot(rest_R_.col(1))) > 0.5 * k_.size[1];
  }

  // The solver's constraint list for the active set `key`: one friction cone per
  // patch point of the active contacts, then the support's (the cones read only
  // their friction coefficient: copied when the set changes, not at each step).
  void cones(int key, const int *active, int na) {
    if (key == cone_key_) return;
    const int P = static_cast<int>(k_.offsets.size());
    cone_models_.clear();
    cone_datas_.clear();
    for (int j = 0; j < na; ++j)
      for (int p = 0; p < P; ++p) {
        cone_models_.push_back(centres_[active[j]]);
        cone_datas_.push_back(centre_datas_[active[j]]);
      }
    if (supported_)
      for (std::size_t j = 0; j < support_.size(); ++j) {
        cone_models_.push_back(support_[j]);
        cone_datas_.push_back(support_datas_[j]);
      }
    cone_key_ = key;
  }

  // ImpulseSolver.solve: the first solver warm-started from the last impulses of
  // the same active set, the other one from its iterate when it fails.
  void solve(double t, const Mat &G, const Vec &g, const Models &models, const Datas &datas, int key,
             SolveStats &stats) {
    const int size = static_cast<int>(g.size());
    pinocchio::DelassusOperatorDense &delassus = cached_delassus(size);
    delassus.rebuild(G);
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

  // The Delassus operator of a problem of `size` rows (its storage kept; rebuilt from G at each solve).
  pinocchio::DelassusOperatorDense &cached_delassus(int size) {
    auto it = delassus_.find(size);
    if (it == delassus_.end()) it = delassus_.emplace(size, std::make_unique<pinocchio::DelassusOperatorDense>()).first;
    return *it->second;
  }

  // ContactPlant._substep: one velocity-level step of size h at time t, with tau_ the robot's net torque.
  void substep(double t, double h, SolveStats &stats, StepOutputs &out) {
    // One pass for the placements, the joint Jacobians (crba's WORLD convention
    // computes data.oMi and data.J as computeJointJacobians does) and the upper
    // triangle of M, then M = U D U^T along the tree (the robot's and the box's
    // blocks apart): every M^-1 product below is a pair of sparse triangular
    // solves (the Python plant forms M^-1 with computeMinverse: the same to round-off).
    // (q as an Eigen::Ref: the pin wheel's compiled crba, not one instantiated from the headers.)
    pinocchio::crba(model_, data_, CRef(q_), pinocchio::Convention::WORLD);
    pinocchio::updateFramePlacements(model_, data_);
    pinocchio::cholesky::decompose(model_, data_);
    tau_ -= k_.damping.cwiseProduct(v_);  // B v, applied here (eq. 8)
    tau_ -= pinocchio::nonLinearEffects(model_, data_, q_, v_);
    pinocchio::cholesky::solve(model_, data_, tau_);  // M^-1 tau, in place
    v_free_ = v_ + h * tau_;
    const Mat3 R_box = data_.oMi[k_.box_joint].rotation();
    const Vec3 p_box = data_.oMi[k_.box_joint].translation();
    std::array<Vec3, 2> errors;
    int active[2], na = 0;
    for (int i = 0; i < 2; ++i) {
      out.lost[i] = !contact_error(i, R_box, p_box, errors[i]);
      out.gaps[i] = out.lost[i] ? 0.0 : errors[i][2];
      if (!out.lost[i]) active[na++] = i;
    }
    out.normal.setZero();
    out.tangential.setZero();
    out.slip.setZero();
    out.sliding = {false, false};
    out.support_force = 0.0;
    Vec &v_next = v_free_;
    if (na > 0 || supported_) {
      // Rows: the active contacts' patch points, then (while it holds the box) the support's points.
      const int P = static_cast<int>(k_.offsets.size());
      const int S = static_cast<int>(support_.size());
      const int tip_rows = 3 * P * na;
      const int rows = tip_rows + (supported_ ? 3 * S : 0);
      J_.setZero(rows, model_.nv);
      g_.resize(rows);
      // Drift: a gap closes within the step at the latest; a penetration and the
      // tangential error from the anchor lose the fraction baumgarte per step,
      // at most correction_speed (ContactPlant._drift).
      const double vmax = k_.correction_speed;
      auto clipped = [vmax](double x) { return std::min(std::max(x, -vmax), vmax); };
      auto drift = [&](const Vec3 &e) {
        return Vec3(clipped(k_.baumgarte * e[0] / h), clipped(k_.baumgarte * e[1] / h),
                    e[2] > 0 ? e[2] / h : clipped(k_.baumgarte * e[2] / h));
      };
      if (na > 0) {
        patch_jacobian(active, na, R_box);
        for (int j = 0; j < na; ++j) {
          const Vec3 corr = drift(errors[active[j]]);
          for (int p = 0; p < P; ++p) g_.segment<3>(3 * (j * P + p)) = corr;
        }
      }
      if (supported_) {
        support_errors(R_box, p_box, tip_rows);
        for (int j = 0; j < S; ++j) g_.segment<3>(tip_rows + 3 * j) = drift(Vec3(0.0, 0.0, support_gaps_[j]));
      }
      // The Delassus matrix J M^-1 J^T = Y^T D^-1 Y, Y = U^-1 J^T.
      Y_ = J_.transpose();
      pinocchio::cholesky::Uiv(model_, data_, Y_);
      DY_.noalias() = data_.Dinv.asDiagonal() * Y_;
      G_.noalias() = Y_.transpose() * DY_;
      g_.noalias() += J_ * v_free_;
      // The active set's key (ImpulseSolver's (*active, supported)).
      const int base = na == 2 ? 2 : (na == 0 ? 3 : active[0]);
      const int key = base + (supported_ ? 4 : 0);
      cones(key, active, na);
      solve(t, G_, g_, cone_models_, cone_datas_, key, stats);
      const Vec &lam = guess_;
      dv_.noalias() = J_.transpose() * lam;
      pinocchio::cholesky::solve(model_, data_, dv_);  // M^-1 J^T lam
      v_next += dv_;
      sigma_.noalias() = J_ * v_next;
      for (int j = 0; j < na; ++j) {
        const int i = active[j];
        double nz = 0.0;
        Vec2 ft = Vec2::Zero();
        double speed_max = 0.0;
        bool sliding = false;
        for (int p = 0; p < P; ++p) {
          const int r = 3 * (j * P + p);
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
    // Both contacts in stick, the support gone: the next step may be a stick step.
    sticking_ = !supported_;
    for (int i = 0; i < 2; ++i)
      sticking_ = sticking_ && !out.lost[i] && !out.sliding[i] && out.normal[i] > 1e-6;
  }

  // ContactPlant._save / _restore: what a stick step changes (the state, the
  // anchors, the warm start, the failed solves in a row, the period's statistics;
  // the ADMM's rho stays as the step's solve left it).
  // Each member a stick step changes, beside its saved copy (one list for save and restore).
  template <class Copy>
  void rewindable(Copy &&copy) {
    copy(q_, saved_q_);
    copy(v_, saved_v_);
    copy(guess_, saved_guess_);
    copy(has_anchor_, saved_has_anchor_);
    copy(anchor_, saved_anchor_);
    copy(guess_key_, saved_guess_key_);
    copy(streak_, saved_streak_);
  }

  void save(const SolveStats &stats) {
    rewindable([](const auto &now, auto &saved) { saved = now; });
    saved_stats_ = stats;
  }

  void restore(SolveStats &stats) {
    rewindable([](auto &now, const auto &saved) { now = saved; });
    const int steps = stats.steps, retaken = stats.retaken;
    stats = saved_stats_;
    stats.steps = steps;
    stats.retaken = retaken;
    sticking_ = true;  // it held before the step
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
  Models centres_, cone_models_, support_;
  Datas centre_datas_, cone_datas_, support_datas_;
  Vec q_, v_, tau_, v_free_, dv_, dq_, qn_, g_, sigma_, guess_, support_gaps_, spin_;
  Mat J_, Y_, DY_, G_;
  Rows3 Jc3_;
  Vec3 rest_p_ = Vec3::Zero(), plane_ = Vec3::Zero();
  Mat3 rest_R_ = Mat3::Identity();
  Matrix6x Jw_, Jb_;
  bool supported_ = true, sticking_ = false;
  std::array<bool, 2> has_anchor_{{false, false}}, saved_has_anchor_{{false, false}};
  std::array<Vec2, 2> anchor_, saved_anchor_;
  int guess_key_ = -1, cone_key_ = -1, streak_ = 0, saved_guess_key_ = -1, saved_streak_ = 0;
  Vec saved_q_, saved_v_, saved_guess_;
  SolveStats saved_stats_;
  std::map<int, std::unique_ptr<Admm>> admm_;
  std::map<int, std::unique_ptr<Pgs>> pgs_;
  std::map<int, std::unique_ptr<pinocchio::DelassusOperatorDense>> delassus_;
};

}  // namespace dsc
