// The compiled plant step of dsc_framework: one control period of the
// sampled-data loop (dsc_framework.simulation) in a single call.
//
// It is the Python engine's Plant._accel / Plant._actual and the loop's RK4
// written on Pinocchio's C++ API, with the same formulas in the same order:
//   * eq. 8 of the paper: M q'' + C q' + G + B q' = u + J^T F - W, by ABA;
//   * the grasp forces of eq. 3-7 (FrictionGrasp._forces) and the "actual"
//     load relation solved in closed form (FrictionGrasp.solve_coupled);
//   * classical RK4 with the torque held over the period (zero-order hold),
//     the disturbance at every stage's time (tabulated by the caller).
// Also the controllers' shared inverse dynamics (control/base.py):
//   tau = RNEA(q, v, a_des) + B v - sum J^T F_hat  (eq. 8 solved for u, erratum 4),
// with the expected load forces F_hat tabulated per tick.
// Built and loaded by dsc_framework.native (our design choice: the Python
// engine stays the reference, tests/test_native.py checks that both agree).

#if __has_include(<pinocchio/multibody/model.hpp>)
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#else
#include <pinocchio/multibody.hpp>
#endif
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <boost/python.hpp>

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace bp = boost::python;
using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using VecMap = Eigen::Map<Eigen::VectorXd>;
// Arguments typed as Pinocchio's explicit instantiations take them (the
// library's compiled algorithms are called, nothing is re-instantiated here).
using CRef = Eigen::Ref<const Eigen::VectorXd>;
using Matrix6x = pinocchio::Data::Matrix6x;

namespace {

// A float64, C-contiguous numpy array held for the duration of a run.
struct Buffer {
  Py_buffer view{};
  bool held = false;
  double *data = nullptr;
  Py_ssize_t size = 0;

  void bind(const bp::object &obj, Py_ssize_t expected, const char *name, bool writable) {
    release();
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj.ptr(), &view, flags) != 0) {
      PyErr_Clear();
      throw std::invalid_argument(std::string(name) + ": expected a C-contiguous float64 array" +
                                  (writable ? " (writable)" : ""));
    }
    held = true;
    if (view.format == nullptr || std::string(view.format) != "d") {
      release();
      throw std::invalid_argument(std::string(name) + ": expected float64 data");
    }
    size = view.len / static_cast<Py_ssize_t>(sizeof(double));
    if (expected >= 0 && size != expected) {
      std::ostringstream msg;
      msg << name << ": expected " << expected << " numbers, got " << size;
      release();
      throw std::invalid_argument(msg.str());
    }
    data = static_cast<double *>(view.buf);
  }
  void release() {
    if (held) PyBuffer_Release(&view);
    held = false;
    data = nullptr;
    size = 0;
  }
  ~Buffer() { release(); }
};

// The grasp forces of one load acceleration (FrictionGrasp._forces, eq. 3-7).
struct Forces {
  Vec3 tip1, tip2;  // force the load applies to tip 1 and tip 2 [N], world axes
  double N1 = 0, N2 = 0, use1 = 0, use2 = 0;
};

class NativePlant {
 public:
  NativePlant(const pinocchio::Model &model, bp::object damping, int frame1, int frame2, double mass, double mu,
              double squeeze_c, bp::object normal, bp::object gravity, bool actual)
      : model_(model), data_(model_), grasp_(frame1 >= 0), actual_(actual), mass_(mass), mu_(mu), c_(squeeze_c) {
    const int nv = model_.nv;
    Buffer b;
    b.bind(damping, nv, "damping", false);
    damping_ = VecMap(b.data, nv);
    if (grasp_) {
      if (frame1 >= static_cast<int>(model_.nframes) || frame2 < 0 || frame2 >= static_cast<int>(model_.nframes))
        throw std::invalid_argument("grasp frame index out of range");
      f1_ = static_cast<pinocchio::FrameIndex>(frame1);
      f2_ = static_cast<pinocchio::FrameIndex>(frame2);
      b.bind(normal, 3, "normal", false);
      n_ = Eigen::Map<Vec3>(b.data);
      b.bind(gravity, 3, "gravity", false);
      g_ = Eigen::Map<Vec3>(b.data);
    }
    J6_.setZero(6, nv);
    J_.setZero(6, nv);
    Y_.setZero(nv, 6);
    tau_.setZero(nv);
    tau_b_.setZero(nv);
    iq_.setZero(model_.nq);
    idv_.setZero(nv);
    a0_.setZero(nv);
    for (auto *x : {&q2_, &q3_, &q4_, &qn_}) x->setZero(model_.nq);
    for (auto *x : {&a1_, &a2_, &a3_, &a4_, &v2_, &v3_, &v4_, &vn_, &un_, &dq_}) x->setZero(nv);
  }

  int nq() const { return model_.nq; }
  int nv() const { return model_.nv; }

  // Bind the run's tables and record arrays (all float64, C-contiguous; see
  // dsc_framework.native.NativeStepper for their shapes).
  void bind(bp::object rec_q, bp::object rec_v, bp::object W, bp::object W_last, bp::object H, bp::object held,
            bp::object ref_forces, bp::object rec_tips, bp::list tip_frames, bp::object rec_fc, bp::object rec_use,
            int substeps, double max_v2) {
    const Py_ssize_t nq = model_.nq, nv = model_.nv;
    if (substeps < 1) throw std::invalid_argument("substeps must be >= 1");
    substeps_ = substeps;
    max_v2_ = max_v2;
    rec_q_.bind(rec_q, -1, "rec_q", true);
    N_ = rec_q_.size / nq;
    if (N_ < 2 || N_ * nq != rec_q_.size) throw std::invalid_argument("rec_q: expected (N, nq) with N >= 2");
    rec_v_.bind(rec_v, N_ * nv, "rec_v", true);
    W_.bind(W, (N_ - 1) * (2 * substeps + 1) * nv, "W", false);
    W_last_.bind(W_last, nv, "W_last", false);
    H_.bind(H, N_ - 1, "H", false);
    held_.bind(held, N_, "held", false);
    ref_.bind(ref_forces, -1, "ref_forces", false);
    if (ref_.size != 0 && ref_.size != N_ * 6) throw std::invalid_argument("ref_forces: expected (N, 2, 3) or empty");
    tips_.clear();
    for (bp::ssize_t i = 0; i < bp::len(tip_frames); ++i) {
      int fid = bp::extract<int>(tip_frames[i]);
      if (fid < 0 || fid >= static_cast<int>(model_.nframes)) throw std::invalid_argument("tip frame index out of range");
      tips_.push_back(static_cast<pinocchio::FrameIndex>(fid));
    }
    rec_tips_.bind(rec_tips, N_ * static_cast<Py_ssize_t>(tips_.size()) * 3, "rec_tips", true);
    rec_fc_.bind(rec_fc, N_ * 6, "rec_fc", true);
    rec_use_.bind(rec_use, N_ * 2, "rec_use", true);
    branch_ = 1.0;
  }

  void unbind() {
    for (auto *b : {&rec_q_, &rec_v_, &W_, &W_last_, &H_, &held_, &ref_, &rec_tips_, &rec_fc_, &rec_use_}) b->release();
    N_ = 0;
  }

  // One control period from tick k: records the tool frames at q_k (and the
  // contact forces at the period's first stage, "actual" mode), integrates to tick k+1 into
  // rec_q[k+1], rec_v[k+1]. Returns 0, or 1 if |v|^2 >= max_v2, 2 if the state
  // is not finite. At the last tick only the records are made.
  int tick(int k, bp::object u_obj) {
    if (k < 0 || k >= N_) throw std::invalid_argument("tick index out of range (bind the run first)");
    const int nq = model_.nq, nv = model_.nv;
    u_.bind(u_obj, nv, "u", false);
    un_ = VecMap(u_.data, nv);
    u_.release();
    VecMap q(rec_q_.data + static_cast<Py_ssize_t>(k) * nq, nq);
    VecMap v(rec_v_.data + static_cast<Py_ssize_t>(k) * nv, nv);
    if (!tips_.empty()) {
      pinocchio::forwardKinematics(model_, data_, CRef(q));
      double *out = rec_tips_.data + static_cast<Py_ssize_t>(k) * tips_.size() * 3;
      for (std::size_t i = 0; i < tips_.size(); ++i) {
        const Vec3 p = pinocchio::updateFramePlacement(model_, data_, tips_[i]).translation();
        for (int j = 0; j < 3; ++j) out[3 * i + j] = p[j];
      }
    }
    const bool held = grasp_ && held_.data[k] != 0.0;
    const double *rf = (held && ref_.size != 0) ? ref_.data + static_cast<Py_ssize_t>(k) * 6 : nullptr;
    Forces forces;
    if (k + 1 == N_) {
      tau_ = un_ - VecMap(W_last_.data, nv);
      accel(q, v, tau_, held, rf, a1_, held ? &forces : nullptr);
      if (held && actual_) record(k, forces);
      return 0;
    }
    const int S = substeps_, stride = (2 * S + 1) * nv;
    const double h = H_.data[k];
    const double *Wk = W_.data + static_cast<Py_ssize_t>(k) * stride;
    qn_ = q;
    vn_ = v;
    for (int s = 0; s < S; ++s) {
      const int j = 2 * s;
      // RK4 over [t_k, t_k+1) with the torque held (zero-order hold).
      tau_ = un_ - Eigen::Map<const Vec>(Wk + j * nv, nv);
      accel(qn_, vn_, tau_, held, rf, a1_, (s == 0 && held) ? &forces : nullptr);
      if (s == 0 && held && actual_) record(k, forces);
      integrate(qn_, 0.5 * h * vn_, q2_);
      v2_ = vn_ + 0.5 * h * a1_;
      tau_ = un_ - Eigen::Map<const Vec>(Wk + (j + 1) * nv, nv);
      accel(q2_, v2_, tau_, held, rf, a2_, nullptr);
      integrate(qn_, 0.5 * h * v2_, q3_);
      v3_ = vn_ + 0.5 * h * a2_;
      accel(q3_, v3_, tau_, held, rf, a3_, nullptr);
      integrate(qn_, h * v3_, q4_);
      v4_ = vn_ + h * a3_;
      tau_ = un_ - Eigen::Map<const Vec>(Wk + (j + 2) * nv, nv);
      accel(q4_, v4_, tau_, held, rf, a4_, nullptr);
      dq_ = (h / 6.0) * (vn_ + 2.0 * v2_ + 2.0 * v3_ + v4_);
      integrate(qn_, dq_, q2_);
      qn_ = q2_;
      vn_ = vn_ + (h / 6.0) * (a1_ + 2.0 * a2_ + 2.0 * a3_ + a4_);
    }
    VecMap(rec_q_.data + static_cast<Py_ssize_t>(k + 1) * nq, nq) = qn_;
    VecMap(rec_v_.data + static_cast<Py_ssize_t>(k + 1) * nv, nv) = vn_;
    const double vv = vn_.squaredNorm(), qq = qn_.squaredNorm();
    if (vv < max_v2_ && std::isfinite(qq)) return 0;
    return (std::isfinite(vv) && std::isfinite(qq)) ? 1 : 2;
  }

  // The plant's acceleration at one state (for the tests): a_out = q''.
  // ref_forces: (2, 3) forces on the tips ("reference" mode) or empty.
  bp::tuple acceleration(bp::object q_obj, bp::object v_obj, bp::object tau_obj, bool held, bp::object ref_obj) {
    const int nq = model_.nq, nv = model_.nv;
    Buffer qb, vb, tb, rb;
    qb.bind(q_obj, nq, "q", false);
    vb.bind(v_obj, nv, "v", false);
    tb.bind(tau_obj, nv, "tau", false);
    rb.bind(ref_obj, -1, "ref_forces", false);
    if (rb.size != 0 && rb.size != 6) throw std::invalid_argument("ref_forces: expected (2, 3) or empty");
    Vec q = VecMap(qb.data, nq), v = VecMap(vb.data, nv), tau = VecMap(tb.data, nv), a(nv);
    held = held && grasp_;
    Forces f;
    accel(q, v, tau, held, rb.size ? rb.data : nullptr, a, held ? &f : nullptr);
    bp::list out;
    for (int i = 0; i < nv; ++i) out.append(a[i]);
    bp::list fl;
    for (int i = 0; i < 3; ++i) fl.append(f.tip1[i]);
    for (int i = 0; i < 3; ++i) fl.append(f.tip2[i]);
    return bp::make_tuple(out, fl, bp::make_tuple(f.N1, f.N2), bp::make_tuple(f.use1, f.use2));
  }

 private:
  template <typename Q, typename D, typename O>
  void integrate(const Q &q, const D &dv, O &out) {
    if (model_.nq == model_.nv) {
      out = q + dv;
    } else {
      iq_ = q;
      idv_ = dv;
      pinocchio::integrate(model_, iq_, idv_, out);
    }
  }

  void record(int k, const Forces &f) {
    double *fc = rec_fc_.data + static_cast<Py_ssize_t>(k) * 6;
    for (int j = 0; j < 3; ++j) {
      fc[j] = f.tip1[j];
      fc[3 + j] = f.tip2[j];
    }
    rec_use_.data[2 * k] = f.use1;
    rec_use_.data[2 * k + 1] = f.use2;
  }

  // FrictionGrasp._forces: eq. 3 (f = m (a - g)), eq. 4-7 (the squeeze).
  Forces forces_of(const Vec3 &a) const {
    Forces out;
    const Vec3 f = mass_ * (a - g_);
    const double f_n = n_.dot(f);
    const Vec3 half_t = 0.5 * (f - f_n * n_);
    const double half = std::sqrt(half_t.dot(half_t));
    const double n_min = 2.0 * c_ * half;
    out.N1 = n_min + std::max(0.0, -f_n);
    out.N2 = n_min + std::max(0.0, f_n);
    out.tip1 = out.N1 * n_ - half_t;
    out.tip2 = -out.N2 * n_ - half_t;
    const double inf = std::numeric_limits<double>::infinity();
    out.use1 = out.N1 > 0 ? half / (mu_ * out.N1) : (half == 0 ? 0.0 : inf);
    out.use2 = out.N2 > 0 ? half / (mu_ * out.N2) : (half == 0 ? 0.0 : inf);
    return out;
  }

  // FrictionGrasp.solve_coupled: a = a0 + G1 t1(a) + G2 t2(a), on each branch
  // of sign(f_n) a quadratic in the squeeze N (see its docstring).
  Forces solve_coupled(const Vec3 &a0, const Mat3 &G1, const Mat3 &G2, double first) const {
    const Vec3 G1n = G1 * n_, G2n = G2 * n_;
    const Mat3 GP = -0.5 * mass_ * ((G1 + G2) - (G1n + G2n) * n_.transpose());
    const Vec3 dn = G1n - G2n;
    double best_violation = -1.0;
    Vec3 best;
    for (double sign : {first, -first}) {
      const Vec3 &Gkn = sign > 0 ? G2n : G1n;
      const Mat3 GL = GP - mass_ * Gkn * n_.transpose();
      const Mat3 A = Mat3::Identity() - GL;
      const Vec3 rhs = a0 - GL * g_;
      const double det = A.determinant();
      if (det == 0.0 || !std::isfinite(det)) throw std::runtime_error("dsc-grasp-singular");
      const Mat3 inv = A.inverse();
      const Vec3 alpha = inv * rhs, beta = inv * dn;
      const Vec3 d = alpha - g_;
      const double dn_ = d.dot(n_), bn = beta.dot(n_);
      const Vec3 u = mass_ * (d - dn_ * n_), w = mass_ * (beta - bn * n_);
      const double qa = 1.0 - c_ * c_ * w.squaredNorm();
      const double qb = -2.0 * c_ * c_ * u.dot(w);
      const double qc = -c_ * c_ * u.squaredNorm();
      if (qa <= 0.0) {
        std::ostringstream msg;
        msg.precision(17);
        msg << "dsc-grasp-unbounded " << std::sqrt(1.0 - qa);
        throw std::runtime_error(msg.str());
      }
      const double N = (-qb + std::sqrt(std::max(qb * qb - 4.0 * qa * qc, 0.0))) / (2.0 * qa);
      const Vec3 a = alpha + beta * N;
      const double f_n = mass_ * (dn_ + bn * N);
      const double violation = std::max(0.0, -sign * f_n);
      if (violation == 0.0) return forces_of(a);
      if (best_violation < 0 || violation < best_violation) {
        best_violation = violation;
        best = a;
      }
    }
    return forces_of(best);
  }

  // Plant._accel: eq. 8 by ABA, with the grasp forces when the load is held.
  template <typename Q, typename V>
  void accel(const Q &q, const V &v, const Vec &tau_net, bool held, const double *ref, Vec &a_out, Forces *rec) {
    const int nv = model_.nv;
    const CRef qr(q), vr(v);
    tau_b_ = tau_net - damping_.cwiseProduct(v);
    if (!held) {
      a_out = pinocchio::aba(model_, data_, qr, vr, CRef(tau_b_));
      return;
    }
    if (!actual_) {  // "reference": the tick's forces, J^T F added to the torque
      pinocchio::computeJointJacobians(model_, data_, qr);
      for (int i = 0; i < 2; ++i) {
        J6_.setZero();
        pinocchio::getFrameJacobian(model_, data_, i == 0 ? f1_ : f2_, pinocchio::LOCAL_WORLD_ALIGNED, J6_);
        tau_b_.noalias() += J6_.topRows<3>().transpose() * Eigen::Map<const Vec3>(ref + 3 * i);
      }
      a_out = pinocchio::aba(model_, data_, qr, vr, CRef(tau_b_));
      return;  // the caller has the tick's forces (they do not depend on the state)
    }
    // "actual": Plant._actual (the load acceleration = the tips' mean).
    // ABA in the world convention leaves what computeMinverse(model, data)
    // needs; M^-1 is taken before the kinematics passes below reuse data.
    a0_ = pinocchio::aba(model_, data_, qr, vr, CRef(tau_b_), pinocchio::Convention::WORLD);
    pinocchio::computeMinverse(model_, data_);
    pinocchio::forwardKinematics(model_, data_, qr, vr, CRef(a0_));
    const Vec3 acc =
        pinocchio::getFrameClassicalAcceleration(model_, data_, f1_, pinocchio::LOCAL_WORLD_ALIGNED).linear() +
        pinocchio::getFrameClassicalAcceleration(model_, data_, f2_, pinocchio::LOCAL_WORLD_ALIGNED).linear();
    pinocchio::computeJointJacobians(model_, data_, qr);
    J6_.setZero();
    pinocchio::getFrameJacobian(model_, data_, f1_, pinocchio::LOCAL_WORLD_ALIGNED, J6_);
    J_.topRows<3>() = J6_.topRows<3>();
    J6_.setZero();
    pinocchio::getFrameJacobian(model_, data_, f2_, pinocchio::LOCAL_WORLD_ALIGNED, J6_);
    J_.bottomRows<3>() = J6_.topRows<3>();
    data_.Minv.triangularView<Eigen::StrictlyLower>() = data_.Minv.transpose().triangularView<Eigen::StrictlyLower>();
    Y_.noalias() = data_.Minv * J_.transpose();
    const Eigen::Matrix<double, 3, Eigen::Dynamic> G = 0.5 * ((J_.topRows<3>() + J_.bottomRows<3>()) * Y_);
    const Forces f = solve_coupled(0.5 * acc, G.leftCols<3>(), G.rightCols<3>(), branch_);
    branch_ = f.N2 >= f.N1 ? 1.0 : -1.0;
    Eigen::Matrix<double, 6, 1> t;
    t << f.tip1, f.tip2;
    a_out = a0_ + Y_ * t;
    (void)nv;
    if (rec != nullptr) *rec = f;
  }

  pinocchio::Model model_;
  pinocchio::Data data_;
  Vec damping_;
  bool grasp_, actual_;
  double mass_, mu_, c_;
  Vec3 n_ = Vec3::UnitX(), g_ = Vec3::Zero();
  pinocchio::FrameIndex f1_ = 0, f2_ = 0;
  double branch_ = 1.0;
  // the run
  int N_ = 0, substeps_ = 1;
  double max_v2_ = 0;
  Buffer rec_q_, rec_v_, W_, W_last_, H_, held_, ref_, rec_tips_, rec_fc_, rec_use_, u_;
  std::vector<pinocchio::FrameIndex> tips_;
  // work space
  Matrix6x J6_;
  Mat J_, Y_;
  Vec tau_, tau_b_, iq_, idv_, a0_, q2_, q3_, q4_, qn_, a1_, a2_, a3_, a4_, v2_, v3_, v4_, vn_, un_, dq_;
};

// The controllers' inverse dynamics on the controller's own model
// (RobotModel.inverse_dynamics_unchecked with the expected load wrenches).
class NativeInverseDynamics {
 public:
  NativeInverseDynamics(const pinocchio::Model &model, bp::object damping, int frame1, int frame2)
      : model_(model), data_(model_), grasp_(frame1 >= 0) {
    Buffer b;
    b.bind(damping, model_.nv, "damping", false);
    damping_ = VecMap(b.data, model_.nv);
    if (grasp_) {
      if (frame1 >= static_cast<int>(model_.nframes) || frame2 < 0 || frame2 >= static_cast<int>(model_.nframes))
        throw std::invalid_argument("grasp frame index out of range");
      f1_ = static_cast<pinocchio::FrameIndex>(frame1);
      f2_ = static_cast<pinocchio::FrameIndex>(frame2);
    }
    J6_.setZero(6, model_.nv);
  }

  // hat: (N, 2, 3) forces the load is expected to apply to the tips; held: (N,)
  // 1.0 where the load is held; rec_tau: (N, nv), row k receives tick k's torque.
  void bind(bp::object hat, bp::object held, bp::object rec_tau) {
    held_.bind(held, -1, "held", false);
    N_ = static_cast<int>(held_.size);
    hat_.bind(hat, static_cast<Py_ssize_t>(N_) * 6, "hat", false);
    tau_.bind(rec_tau, static_cast<Py_ssize_t>(N_) * model_.nv, "rec_tau", true);
  }

  void unbind() {
    for (auto *b : {&held_, &hat_, &tau_}) b->release();
    N_ = 0;
  }

  // rec_tau[k] = RNEA(q, v, a) + B v - J_1^T F_hat_1 - J_2^T F_hat_2 (the last two while held).
  void torque(int k, bp::object q_obj, bp::object v_obj, bp::object a_obj) {
    if (k < 0 || k >= N_) throw std::invalid_argument("tick index out of range (bind the run first)");
    const int nq = model_.nq, nv = model_.nv;
    q_.bind(q_obj, nq, "q", false);
    v_.bind(v_obj, nv, "v", false);
    a_.bind(a_obj, nv, "a", false);
    const CRef q(VecMap(q_.data, nq)), v(VecMap(v_.data, nv)), a(VecMap(a_.data, nv));
    VecMap out(tau_.data + static_cast<Py_ssize_t>(k) * nv, nv);
    out = pinocchio::rnea(model_, data_, q, v, a);
    out += damping_.cwiseProduct(v);
    if (grasp_ && held_.data[k] != 0.0) {
      pinocchio::computeJointJacobians(model_, data_, q);
      const double *w = hat_.data + static_cast<Py_ssize_t>(k) * 6;
      for (int i = 0; i < 2; ++i) {
        J6_.setZero();
        pinocchio::getFrameJacobian(model_, data_, i == 0 ? f1_ : f2_, pinocchio::LOCAL_WORLD_ALIGNED, J6_);
        out.noalias() -= J6_.topRows<3>().transpose() * Eigen::Map<const Vec3>(w + 3 * i);
      }
    }
    q_.release();
    v_.release();
    a_.release();
  }

 private:
  pinocchio::Model model_;
  pinocchio::Data data_;
  Vec damping_;
  bool grasp_;
  pinocchio::FrameIndex f1_ = 0, f2_ = 0;
  int N_ = 0;
  Buffer held_, hat_, tau_, q_, v_, a_;
  Matrix6x J6_;
};

}  // namespace

BOOST_PYTHON_MODULE(_dsc_native) {
  bp::class_<NativeInverseDynamics, boost::noncopyable>(
      "NativeInverseDynamics", bp::init<const pinocchio::Model &, bp::object, int, int>())
      .def("bind", &NativeInverseDynamics::bind)
      .def("unbind", &NativeInverseDynamics::unbind)
      .def("torque", &NativeInverseDynamics::torque);
  bp::class_<NativePlant, boost::noncopyable>(
      "NativePlant", bp::init<const pinocchio::Model &, bp::object, int, int, double, double, double, bp::object,
                              bp::object, bool>())
      .add_property("nq", &NativePlant::nq)
      .add_property("nv", &NativePlant::nv)
      .def("bind", &NativePlant::bind)
      .def("unbind", &NativePlant::unbind)
      .def("tick", &NativePlant::tick)
      .def("acceleration", &NativePlant::acceleration);
}
