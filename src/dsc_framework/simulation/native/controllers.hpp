// The built-in controllers' laws in C++: the twins of dsc_framework.control's
// DynamicSurface (dsc), SlidingMode (smc), ComputedTorque (ctc),
// NeuralDynamicSurface (rbf_dsc) and SlotineLi (adaptive), the same formulas in
// the same order as the Python classes (each cites the equation its class does).
// The compiled loop (loop.hpp) runs them tick by tick; the twin tests
// (tests/simulation/test_native_laws.py) compare them with the Python classes
// method by method. The gains and the initial state come from the Python
// controller instance (Controller.native_law), never from here.
// Plain C++ on Eigen and Pinocchio.
#pragma once

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "laws.hpp"
#include "torque_regressor.hpp"  // the library's compiled regressor, declared only

namespace dsc {

// One tick's inputs: the measured state, the references, and the expected load
// forces on the two grasp frames (6 numbers, or null when the load is not held).
struct Tick {
  const double *q, *v, *q_ref, *v_ref, *a_ref, *hat;
};

// A named piece of a law's state (Controller.restore_native_state reads them back).
using Named = std::vector<std::pair<std::string, Vec>>;

// The interface of a controller's twin (dsc_framework.control.base.Controller):
// either an outer law composed with the shared inverse dynamics (composes()),
// or its own torque law; then advance, lyapunov and signals, as the loop calls them.
class ControllerLaw {
 public:
  ControllerLaw(const pinocchio::Model &model, pinocchio::Data &data) : model_(model), data_(data) {
    e_.setZero(model.nv);
  }
  virtual ~ControllerLaw() = default;

  // Outer law + inverse dynamics (true), or the law's own torque() (false).
  virtual bool composes() const { return true; }
  // Controller.outer_law: the desired joint acceleration.
  virtual void outer_law(const Tick &, Eigen::Ref<Vec>) {}
  // Controller.torque_unchecked of a law that does not compose.
  virtual void torque(const Tick &, Eigen::Ref<Vec>) {}
  // Controller.advance. same_tick: called right after outer_law/torque with the
  // same tick (a law may reuse what it computed there; the results are the same).
  virtual void advance(const Tick &, bool same_tick) { (void)same_tick; }
  // Controller.lyapunov of the last advanced tick.
  virtual double lyapunov() const { return std::numeric_limits<double>::quiet_NaN(); }
  // Controller.signals: how many numbers, and writes them in the order of the Python dict.
  virtual int signal_size() const { return 0; }
  virtual void signals(double *) const {}
  // The state after the last advanced tick.
  virtual Named state() const { return {}; }

 protected:
  // Controller.error: e = q - q_ref, on the manifold for nq != nv (pin.difference(q_ref, q)).
  void error(const Tick &t, Vec &e) {
    const int nq = model_.nq, nv = model_.nv;
    const Eigen::Map<const Vec> q(t.q, nq), q_ref(t.q_ref, nq);
    if (nq == nv) {
      e = q - q_ref;
    } else {  // on plain vectors: the pin wheel's compiled difference, not one instantiated from the headers
      qa_ = q_ref;
      qb_ = q;
      pinocchio::difference(model_, qa_, qb_, e);
    }
  }
  static Eigen::Map<const Vec> map(const double *x, int n) { return Eigen::Map<const Vec>(x, n); }

  const pinocchio::Model &model_;
  pinocchio::Data &data_;
  Vec e_, qa_, qb_;  // qa_, qb_: error()'s copies of q_ref and q (nq != nv)
};

// DynamicSurface (control/dynamic_surface.py), eq. 18-23 in the sampled form of
// docs/paper.md, C13.
class DscLaw : public ControllerLaw {
 public:
  // decay = exp(-dt / tau_f) (the instance's); euler: the forward-Euler filter (else the exact one);
  // x2d: the filter state (empty: not started, x2d(0) = x_bar2(0)).
  DscLaw(const pinocchio::Model &model, pinocchio::Data &data, Vec c1, Vec c2, Vec tau_f, Vec decay, double dt,
         bool euler, Vec x2d)
      : ControllerLaw(model, data),
        c1_(std::move(c1)),
        c2_(std::move(c2)),
        tau_f_(std::move(tau_f)),
        decay_(std::move(decay)),
        dt_(dt),
        euler_(euler),
        started_(x2d.size() != 0),
        x2d_(std::move(x2d)) {
    const int nv = model.nv;
    if (!started_) x2d_.setZero(nv);
    for (auto *x : {&S1_, &S2_, &xbar2_, &x2d_dot_}) x->setZero(nv);
  }

  void outer_law(const Tick &t, Eigen::Ref<Vec> a) override {
    surfaces(t);
    a = (x2d_dot_ - S1_) - c2_.cwiseProduct(S2_);  // eq. 23
  }

  void advance(const Tick &t, bool) override {
    surfaces(t);
    V_ = 0.5 * (S1_.dot(S1_) + S2_.dot(S2_));  // eq. 21
    if (euler_) {
      x2d_ = (started_ ? x2d_ : xbar2_) + dt_ * x2d_dot_;
    } else {
      x2d_ = xbar2_ + ((started_ ? x2d_ : xbar2_) - xbar2_).cwiseProduct(decay_);
    }
    started_ = true;
  }

  double lyapunov() const override { return V_; }

  Named state() const override {
    return {{"x2d", started_ ? x2d_ : Vec()}, {"V", Vec::Constant(1, V_)}};
  }

 protected:
  // DynamicSurface.surfaces: S1, S2, x_bar2, x2d' from the current filter state.
  void surfaces(const Tick &t) {
    const int nv = model_.nv;
    error(t, S1_);                                         // eq. 18
    xbar2_ = map(t.v_ref, nv) - c1_.cwiseProduct(S1_);     // eq. 13 (erratum E6 of docs/paper.md)
    const Vec &x2d = started_ ? x2d_ : xbar2_;             // x2d(0) = x_bar2(0), eq. 14
    x2d_dot_ = (xbar2_ - x2d).cwiseQuotient(tau_f_);      // eq. 14
    S2_ = map(t.v, nv) - x2d;                              // eq. 20
  }

  Vec c1_, c2_, tau_f_, decay_;
  double dt_;
  bool euler_, started_;
  Vec x2d_;
  double V_ = std::numeric_limits<double>::quiet_NaN();
  Vec S1_, S2_, xbar2_, x2d_dot_;
};

// NeuralDynamicSurface (control/rbf_dsc.py), (N1)-(N4) of its module docstring on DynamicSurface.
class RbfDscLaw : public DscLaw {
 public:
  using Weights = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

  // centres (nodes x (3 nv + nq)), inv_b2 = 1 / width^2, weights (nodes x nv): the instance's.
  RbfDscLaw(DscLaw surface, Vec gamma, Vec sigma, Weights centres, double inv_b2, Weights weights)
      : DscLaw(std::move(surface)),
        gamma_(std::move(gamma)),
        sigma_(std::move(sigma)),
        centres_(std::move(centres)),
        inv_b2_(inv_b2),
        weights_(std::move(weights)) {
    z_.setZero(centres_.cols());
    phi_.setZero(centres_.rows());
  }

  void outer_law(const Tick &t, Eigen::Ref<Vec> a) override {
    DscLaw::outer_law(t, a);  // eq. 23
    if (!(weights_.array() != 0.0).any()) return;
    basis(t);  // the surfaces of this tick are in place (outer_law computed them)
    a -= weights_.transpose() * phi_;  // (N1)
  }

  void advance(const Tick &t, bool same_tick) override {
    if ((gamma_.array() != 0.0).any()) {
      surfaces(t);
      basis(t);
      const Eigen::RowVectorXd step = (dt_ * gamma_).transpose();
      for (Eigen::Index i = 0; i < weights_.rows(); ++i)  // (N4), forward Euler
        weights_.row(i) += step.cwiseProduct(phi_[i] * S2_.transpose() - sigma_.transpose().cwiseProduct(weights_.row(i)));
    }
    DscLaw::advance(t, same_tick);
  }

  int signal_size() const override { return static_cast<int>(weights_.size()); }
  void signals(double *out) const override { Eigen::Map<Weights>(out, weights_.rows(), weights_.cols()) = weights_; }

  Named state() const override {
    Named s = DscLaw::state();
    s.emplace_back("weights", Eigen::Map<const Vec>(weights_.data(), weights_.size()));
    return s;
  }

 private:
  // NeuralDynamicSurface.basis: phi_i = exp(-|Z - mu_i|^2 / b^2), Z = (S1, S2, q, v), (N2)-(N3).
  void basis(const Tick &t) {
    const int nq = model_.nq, nv = model_.nv;
    z_ << S1_, S2_, map(t.q, nq), map(t.v, nv);
    for (Eigen::Index i = 0; i < centres_.rows(); ++i) {
      const double d2 = (z_.transpose() - centres_.row(i)).squaredNorm();
      phi_[i] = std::exp(-d2 * inv_b2_);
    }
  }

  Vec gamma_, sigma_;
  Weights centres_;
  double inv_b2_;
  Weights weights_;
  Vec z_, phi_;
};

// SlidingMode (control/sliding_mode.py): docs/paper.md, C14.
class SmcLaw : public ControllerLaw {
 public:
  SmcLaw(const pinocchio::Model &model, pinocchio::Data &data, Vec lam, Vec k, Vec phi)
      : ControllerLaw(model, data), lam_(std::move(lam)), k_(std::move(k)), phi_(std::move(phi)) {
    ed_.setZero(model.nv);
    s_.setZero(model.nv);
  }

  void outer_law(const Tick &t, Eigen::Ref<Vec> a) override {
    const int nv = model_.nv;
    error(t, e_);                                   // e = q - q_ref
    ed_ = map(t.v, nv) - map(t.v_ref, nv);          // e'
    s_ = ed_ + lam_.cwiseProduct(e_);               // s = e' + lambda e
    // sat(s / phi) as np.clip: NaN stays NaN (the loop's finiteness check then fails the tick)
    for (int i = 0; i < nv; ++i) {
      const double x = s_[i] / phi_[i];
      s_[i] = std::isnan(x) ? x : std::min(std::max(x, -1.0), 1.0);
    }
    a = (map(t.a_ref, nv) - lam_.cwiseProduct(ed_)) - k_.cwiseProduct(s_);  // a_des = q_ref'' - lambda e' - k sat(s / phi)
  }

 private:
  Vec lam_, k_, phi_, ed_, s_;
};

// ComputedTorque (control/computed_torque.py): docs/paper.md, C15.
class CtcLaw : public ControllerLaw {
 public:
  CtcLaw(const pinocchio::Model &model, pinocchio::Data &data, Vec kp, Vec kd)
      : ControllerLaw(model, data), kp_(std::move(kp)), kd_(std::move(kd)) {}

  void outer_law(const Tick &t, Eigen::Ref<Vec> a) override {
    const int nv = model_.nv;
    error(t, e_);
    a = (map(t.a_ref, nv) - kd_.cwiseProduct(map(t.v, nv) - map(t.v_ref, nv))) - kp_.cwiseProduct(e_);  // a_des
  }

 private:
  Vec kp_, kd_;
};

// SlotineLi (control/adaptive.py), (A1)-(A4) of its module docstring: its own torque law.
class AdaptiveLaw : public ControllerLaw {
 public:
  // grasp: the two frames of the expected load forces (null: no load); damping: the model's B.
  AdaptiveLaw(const pinocchio::Model &model, pinocchio::Data &data, Vec lam, Vec kd, double gamma, double dt,
              Vec damping, const pinocchio::FrameIndex *grasp, Vec theta_hat, double load_scale)
      : ControllerLaw(model, data),
        lam_(std::move(lam)),
        kd_(std::move(kd)),
        gamma_(gamma),
        dt_(dt),
        damping_(std::move(damping)),
        has_grasp_(grasp != nullptr),
        theta_(std::move(theta_hat)),
        load_scale_(load_scale) {
    const int nv = model.nv;
    if (has_grasp_) frames_[0] = grasp[0], frames_[1] = grasp[1];
    for (auto *x : {&ed_, &vr_, &ar_, &s_, &yf_, &zero_, &x_, &a2_}) x->setZero(nv);
    Y_.setZero(nv, theta_.size());
    plus_.setZero(nv, theta_.size());
    J6_.setZero(6, nv);
  }

  bool composes() const override { return false; }

  void torque(const Tick &t, Eigen::Ref<Vec> tau) override {
    terms(t);
    tau = ((Y_ * theta_ + load_scale_ * yf_) + damping_.cwiseProduct(map(t.v, model_.nv))) - kd_.cwiseProduct(s_);  // (A3)
  }

  void advance(const Tick &t, bool same_tick) override {
    if (!same_tick) terms(t);  // the same tick's terms are already in place
    pinocchio::crba(model_, data_, CRef(map(t.q, model_.nq)));  // an Eigen::Ref: the pin wheel's compiled crba
    const auto &M = data_.M;  // its upper triangle (s^T M s / 2)
    V_ = 0.5 * (s_.dot(M.triangularView<Eigen::Upper>() * s_) + s_.dot(M.triangularView<Eigen::StrictlyUpper>() * s_));
    if (gamma_ != 0.0) {
      const double step = dt_ * gamma_;
      theta_ = theta_ - step * (Y_.transpose() * s_);  // (A4)
      load_scale_ -= step * yf_.dot(s_);
    }
  }

  double lyapunov() const override { return V_; }
  int signal_size() const override { return static_cast<int>(theta_.size()) + 1; }
  void signals(double *out) const override {
    Eigen::Map<Vec>(out, theta_.size()) = theta_;
    out[theta_.size()] = load_scale_;
  }
  Named state() const override {
    return {{"theta_hat", theta_}, {"load_scale", Vec::Constant(1, load_scale_)}, {"V", Vec::Constant(1, V_)}};
  }

 private:
  // SlotineLi._terms: Y, y_F and s of this tick (A1-A3).
  void terms(const Tick &t) {
    const int nq = model_.nq, nv = model_.nv;
    const auto q = map(t.q, nq), v = map(t.v, nv), v_ref = map(t.v_ref, nv), a_ref = map(t.a_ref, nv);
    error(t, e_);
    ed_ = v - v_ref;
    vr_ = v_ref - lam_.cwiseProduct(e_);  // (A1)
    ar_ = a_ref - lam_.cwiseProduct(ed_);
    s_ = ed_ + lam_.cwiseProduct(e_);
    yf_.setZero();  // y_F = -sum J^T F_hat (the expected load wrenches; none when not held)
    if (t.hat != nullptr && has_grasp_) {
      pinocchio::computeJointJacobians(model_, data_, CRef(q));
      for (int i = 0; i < 2; ++i) {
        J6_.setZero();
        pinocchio::getFrameJacobian(model_, data_, frames_[i], pinocchio::LOCAL_WORLD_ALIGNED, J6_);
        yf_.noalias() += J6_.topRows<3>().transpose() * Eigen::Map<const Vec3>(t.hat + 3 * i);
      }
      yf_ = -yf_;
    }
    // Y = [Y_rnea(q, v + v_r, 2 a_r) - Y_rnea(q, v - v_r, -2 a_r)] / 4 + Y_rnea(q, 0, 0)   (A2), by polarization
    x_ = v + vr_;
    a2_ = 2.0 * ar_;
    qb_ = q;  // on plain vectors: the pin wheel's compiled regressor (torque_regressor.hpp)
    plus_ = torque_regressor(model_, data_, qb_, x_, a2_);
    x_ = v - vr_;
    a2_ = -2.0 * ar_;
    Y_ = torque_regressor(model_, data_, qb_, x_, a2_);  // minus
    Y_ = 0.25 * (plus_ - Y_);
    Y_ += torque_regressor(model_, data_, qb_, zero_, zero_);  // still
  }

  Vec lam_, kd_;
  double gamma_, dt_;
  Vec damping_;
  bool has_grasp_;
  pinocchio::FrameIndex frames_[2] = {0, 0};
  Vec theta_;
  double load_scale_;
  double V_ = std::numeric_limits<double>::quiet_NaN();
  Vec ed_, vr_, ar_, s_, yf_, zero_, x_, a2_;
  Eigen::MatrixXd Y_, plus_;
  Matrix6x J6_;
};

}  // namespace dsc
