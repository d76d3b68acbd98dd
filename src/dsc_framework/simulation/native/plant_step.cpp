// The compiled plant step of dsc_framework: the native engine of the
// sampled-data loop (dsc_framework.simulation), one control period per call.
//
// Each law is written once, on Pinocchio's C++ API, with the formulas of the
// Python engine (dsc_framework.simulation.python_plant) in the same order: the
// grasp's force law, its coupled solve and the inverse dynamics in laws.hpp, and here
//   * NativePlant::accel: eq. 8, M q'' + C q' + G + B q' = u + J^T F - W, by ABA;
//   * NativePlant::rk4_step: one classical RK4 step with the torque held
//     (zero-order hold), the disturbance at every stage's time (tabulated by the caller).
//   * NativeContactPlant: the contact plant (contact.hpp) over a run, one control
//     period per call, its records and signals written in place.
// The twin_* functions expose each law to the tests (tests/test_native_twins.py),
// which compare them with the Python engine's on random states.
// Parameters arrive as named Python objects (PlantParameters, GraspLaw, RunTables,
// Records of dsc_framework.simulation.stepper), read once by attribute name.
// Grasp failures come back as a status code (STATUS_*) with the loop gain.
// Built and loaded by dsc_framework.simulation.native (our design choice).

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
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "contact.hpp"
#include "laws.hpp"

namespace bp = boost::python;

namespace {

using namespace dsc;
using VecMap = Eigen::Map<Eigen::VectorXd>;
using CVecMap = Eigen::Map<const Eigen::VectorXd>;

// A float64, C-contiguous numpy array held while bound.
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

// A copy of a float64 array of a known size.
Vec copy_array(const bp::object &obj, Py_ssize_t n, const char *name) {
  Buffer b;
  b.bind(obj, n, name, false);
  return CVecMap(b.data, n);
}

bp::list to_list(const double *x, int n) {
  bp::list out;
  for (int i = 0; i < n; ++i) out.append(x[i]);
  return out;
}

GraspLaw law_from(const bp::object &obj) {
  GraspLaw law;
  law.mass = bp::extract<double>(obj.attr("mass"));
  law.mu = bp::extract<double>(obj.attr("mu"));
  law.c = bp::extract<double>(obj.attr("squeeze_constant"));
  law.n = copy_array(obj.attr("normal"), 3, "normal");
  law.g = copy_array(obj.attr("gravity"), 3, "gravity");
  return law;
}

bp::tuple forces_tuple(const Forces &f) {
  return bp::make_tuple(to_list(f.a.data(), 3), to_list(f.tip1.data(), 3), to_list(f.tip2.data(), 3),
                        bp::make_tuple(f.N1, f.N2), bp::make_tuple(f.use1, f.use2));
}

// The two grasp frames of a parameter object (attribute grasp_frames: None or (f1, f2)).
bool frames_from(const bp::object &params, const pinocchio::Model &model, pinocchio::FrameIndex &f1,
                 pinocchio::FrameIndex &f2) {
  const bp::object frames = params.attr("grasp_frames");
  if (frames.is_none()) return false;
  const int a = bp::extract<int>(frames[0]), b = bp::extract<int>(frames[1]);
  const int nf = static_cast<int>(model.nframes);
  if (a < 0 || a >= nf || b < 0 || b >= nf) throw std::invalid_argument("grasp frame index out of range");
  f1 = static_cast<pinocchio::FrameIndex>(a);
  f2 = static_cast<pinocchio::FrameIndex>(b);
  return true;
}

class NativePlant {
 public:
  // params: a PlantParameters (damping, grasp_frames, grasp, actual_load).
  NativePlant(const pinocchio::Model &model, bp::object params) : model_(model), data_(model_) {
    const int nv = model_.nv;
    damping_ = copy_array(params.attr("damping"), nv, "damping");
    const bp::object law = params.attr("grasp");
    grasp_ = !law.is_none() && frames_from(params, model_, f1_, f2_);
    if (grasp_) law_ = law_from(law);
    actual_ = bp::extract<bool>(params.attr("actual_load"));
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
  double loop_gain() const { return loop_gain_; }

  // Bind a run: tables is a RunTables, records a Records (their arrays float64, C-contiguous).
  void bind(bp::object tables, bp::object records) {
    const Py_ssize_t nq = model_.nq, nv = model_.nv;
    const int substeps = bp::extract<int>(tables.attr("substeps"));
    if (substeps < 1) throw std::invalid_argument("substeps must be >= 1");
    substeps_ = substeps;
    rec_q_.bind(records.attr("q"), -1, "q", true);
    N_ = static_cast<int>(rec_q_.size / nq);
    if (N_ < 2 || N_ * nq != rec_q_.size) throw std::invalid_argument("q: expected (N, nq) with N >= 2");
    rec_v_.bind(records.attr("v"), N_ * nv, "v", true);
    W_.bind(tables.attr("W"), (N_ - 1) * (2 * substeps + 1) * nv, "W", false);
    W_last_.bind(tables.attr("W_last"), nv, "W_last", false);
    H_.bind(tables.attr("H"), N_ - 1, "H", false);
    held_.bind(tables.attr("held"), N_, "held", false);
    ref_.bind(tables.attr("ref_forces"), N_ * 6, "ref_forces", false);
    tips_.clear();
    const bp::object frames = tables.attr("tool_frames");
    for (bp::ssize_t i = 0; i < bp::len(frames); ++i) {
      int fid = bp::extract<int>(frames[i]);
      if (fid < 0 || fid >= static_cast<int>(model_.nframes)) throw std::invalid_argument("tip frame index out of range");
      tips_.push_back(static_cast<pinocchio::FrameIndex>(fid));
    }
    rec_tips_.bind(records.attr("tips"), N_ * static_cast<Py_ssize_t>(tips_.size()) * 3, "tips", true);
    rec_fc_.bind(records.attr("contact_forces"), N_ * 6, "contact_forces", true);
    rec_use_.bind(records.attr("friction_use"), N_ * 2, "friction_use", true);
    branch_ = 1.0;
  }

  void unbind() {
    for (auto *b : {&rec_q_, &rec_v_, &W_, &W_last_, &H_, &held_, &ref_, &rec_tips_, &rec_fc_, &rec_use_}) b->release();
    N_ = 0;
  }

  // One control period from tick k with the held torque u: records the tool
  // frames at q_k (and the contact forces at the period's first stage, "actual"
  // mode), integrates to tick k+1 into q[k+1], v[k+1]. At the last tick only
  // the records are made. Returns a status code (loop_gain for an unbounded grasp).
  int advance(int k, bp::object u_obj) {
    if (k < 0 || k >= N_) throw std::invalid_argument("tick index out of range (bind the run first)");
    const int nq = model_.nq, nv = model_.nv;
    u_.bind(u_obj, nv, "u", false);
    un_ = VecMap(u_.data, nv);
    u_.release();
    return period(k);
  }

  // advance with the torque as nv numbers (the compiled loop's call, loop.hpp).
  int tick(int k, const double *u) {
    un_ = CVecMap(u, model_.nv);
    return period(k);
  }

 private:
  int period(int k) {
    const int nq = model_.nq, nv = model_.nv;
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
    const double *rf = held ? ref_.data + static_cast<Py_ssize_t>(k) * 6 : nullptr;
    const bool record_forces = held && actual_;
    Forces forces;
    try {
      if (k + 1 == N_) {
        tau_ = un_ - VecMap(W_last_.data, nv);
        accel(q, v, tau_, held, rf, a1_, &forces);
      } else {
        const int S = substeps_;
        const double h = H_.data[k];
        const double *Wk = W_.data + static_cast<Py_ssize_t>(k) * (2 * S + 1) * nv;
        qn_ = q;
        vn_ = v;
        for (int s = 0; s < S; ++s) rk4_step(un_, Wk + 2 * s * nv, h, held, rf, s == 0 ? &forces : nullptr);
        VecMap(rec_q_.data + static_cast<Py_ssize_t>(k + 1) * nq, nq) = qn_;
        VecMap(rec_v_.data + static_cast<Py_ssize_t>(k + 1) * nv, nv) = vn_;
      }
    } catch (const GraspFailure &fail) {
      loop_gain_ = fail.loop_gain;
      return fail.code;
    }
    if (record_forces) record(k, forces);
    return STATUS_OK;
  }

 public:
  // twin_rk4_step: one RK4 step from (q, v) with stage disturbances W (3, nv).
  bp::tuple twin_step(bp::object q_obj, bp::object v_obj, bp::object u_obj, bp::object W_obj, double h, bool held,
                      bp::object ref_obj) {
    const int nq = model_.nq, nv = model_.nv;
    qn_ = copy_array(q_obj, nq, "q");
    vn_ = copy_array(v_obj, nv, "v");
    const Vec u = copy_array(u_obj, nv, "u"), W = copy_array(W_obj, 3 * nv, "W"), ref = copy_array(ref_obj, 6, "ref");
    held = held && grasp_;
    Forces forces;
    try {
      rk4_step(u, W.data(), h, held, ref.data(), &forces);
    } catch (const GraspFailure &fail) {
      return bp::make_tuple(fail.code, fail.loop_gain, bp::object(), bp::object(), bp::object());
    }
    return bp::make_tuple(static_cast<int>(STATUS_OK), 0.0, to_list(qn_.data(), nq), to_list(vn_.data(), nv), forces_tuple(forces));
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

  // One classical RK4 step of size h from (qn_, vn_) in place, torque u held,
  // disturbance W at the step's start, middle and end (3 x nv numbers). The
  // contact forces of the first stage go to *first (if not null).
  void rk4_step(const Vec &u, const double *W, double h, bool held, const double *rf, Forces *first) {
    const int nv = model_.nv;
    tau_ = u - CVecMap(W, nv);
    accel(qn_, vn_, tau_, held, rf, a1_, first);
    integrate(qn_, 0.5 * h * vn_, q2_);
    v2_ = vn_ + 0.5 * h * a1_;
    tau_ = u - CVecMap(W + nv, nv);
    accel(q2_, v2_, tau_, held, rf, a2_, nullptr);
    integrate(qn_, 0.5 * h * v2_, q3_);
    v3_ = vn_ + 0.5 * h * a2_;
    accel(q3_, v3_, tau_, held, rf, a3_, nullptr);
    integrate(qn_, h * v3_, q4_);
    v4_ = vn_ + h * a3_;
    tau_ = u - CVecMap(W + 2 * nv, nv);
    accel(q4_, v4_, tau_, held, rf, a4_, nullptr);
    dq_ = (h / 6.0) * (vn_ + 2.0 * v2_ + 2.0 * v3_ + v4_);
    integrate(qn_, dq_, q2_);
    qn_ = q2_;
    vn_ = vn_ + (h / 6.0) * (a1_ + 2.0 * a2_ + 2.0 * a3_ + a4_);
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

  // Plant.acceleration_unchecked: eq. 8 by ABA, with the grasp forces when the load is held.
  template <typename Q, typename V>
  void accel(const Q &q, const V &v, const Vec &tau_net, bool held, const double *ref, Vec &a_out, Forces *rec) {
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
    // "actual": Plant's closed form (the load acceleration = the tips' mean).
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
    const Forces f = solve_coupled(law_, 0.5 * acc, G.leftCols<3>(), G.rightCols<3>(), branch_);
    branch_ = f.N2 >= f.N1 ? 1.0 : -1.0;
    Eigen::Matrix<double, 6, 1> t;
    t << f.tip1, f.tip2;
    a_out = a0_ + Y_ * t;
    if (rec != nullptr) *rec = f;
  }

  pinocchio::Model model_;
  pinocchio::Data data_;
  Vec damping_;
  bool grasp_ = false, actual_ = true;
  GraspLaw law_;
  pinocchio::FrameIndex f1_ = 0, f2_ = 0;
  double branch_ = 1.0, loop_gain_ = 0.0;
  // the run
  int N_ = 0, substeps_ = 1;
  Buffer rec_q_, rec_v_, W_, W_last_, H_, held_, ref_, rec_tips_, rec_fc_, rec_use_, u_;
  std::vector<pinocchio::FrameIndex> tips_;
  // work space
  Matrix6x J6_;
  Eigen::MatrixXd J_, Y_;
  Vec tau_, tau_b_, iq_, idv_, a0_, q2_, q3_, q4_, qn_, a1_, a2_, a3_, a4_, v2_, v3_, v4_, vn_, un_, dq_;
};

// The controllers' inverse dynamics on the controller's own model, one tick per call.
class NativeInverseDynamics {
 public:
  // params: damping and grasp_frames (the controller's frame ids of the expected load forces).
  NativeInverseDynamics(const pinocchio::Model &model, bp::object params) : model_(model), data_(model_) {
    damping_ = copy_array(params.attr("damping"), model_.nv, "damping");
    grasp_ = frames_from(params, model_, frames_[0], frames_[1]);
    J6_.setZero(6, model_.nv);
  }

  // tables.hat_forces: (N, 2, 3) forces the load is expected to apply to the
  // tips; tables.hat_held: (N,) 1.0 where they act; records.tau: (N, nv), row k gets tick k's torque.
  void bind(bp::object tables, bp::object records) {
    held_.bind(tables.attr("hat_held"), -1, "hat_held", false);
    N_ = static_cast<int>(held_.size);
    hat_.bind(tables.attr("hat_forces"), static_cast<Py_ssize_t>(N_) * 6, "hat_forces", false);
    tau_.bind(records.attr("tau"), static_cast<Py_ssize_t>(N_) * model_.nv, "tau", true);
  }

  void unbind() {
    for (auto *b : {&held_, &hat_, &tau_}) b->release();
    N_ = 0;
  }

  void torque(int k, bp::object q_obj, bp::object v_obj, bp::object a_obj) {
    if (k < 0 || k >= N_) throw std::invalid_argument("tick index out of range (bind the run first)");
    const int nq = model_.nq, nv = model_.nv;
    q_.bind(q_obj, nq, "q", false);
    v_.bind(v_obj, nv, "v", false);
    a_.bind(a_obj, nv, "a", false);
    const bool held = grasp_ && held_.data[k] != 0.0;
    inverse_dynamics(model_, data_, damping_, CRef(VecMap(q_.data, nq)), CRef(VecMap(v_.data, nv)),
                     CRef(VecMap(a_.data, nv)), frames_, held ? hat_.data + static_cast<Py_ssize_t>(k) * 6 : nullptr,
                     J6_, VecMap(tau_.data + static_cast<Py_ssize_t>(k) * nv, nv));
    q_.release();
    v_.release();
    a_.release();
  }

  // twin_inverse_dynamics: the torque at one state; hat: 6 numbers (or empty: no load forces).
  bp::list twin(bp::object q_obj, bp::object v_obj, bp::object a_obj, bp::object hat_obj) {
    const int nq = model_.nq, nv = model_.nv;
    const Vec q = copy_array(q_obj, nq, "q"), v = copy_array(v_obj, nv, "v"), a = copy_array(a_obj, nv, "a");
    Buffer hb;
    hb.bind(hat_obj, -1, "hat", false);
    if (hb.size != 0 && hb.size != 6) throw std::invalid_argument("hat: expected (2, 3) or empty");
    Vec out(nv);
    inverse_dynamics(model_, data_, damping_, CRef(q), CRef(v), CRef(a), frames_,
                     (grasp_ && hb.size) ? hb.data : nullptr, J6_, out);
    return to_list(out.data(), nv);
  }

 private:
  pinocchio::Model model_;
  pinocchio::Data data_;
  Vec damping_;
  bool grasp_ = false;
  pinocchio::FrameIndex frames_[2] = {0, 0};
  int N_ = 0;
  Buffer held_, hat_, tau_, q_, v_, a_;
  Matrix6x J6_;
};

// The contact plant over a run: ContactStepper's advance from the grasp tick on
// (dsc_framework.simulation.contact_stepper), with ContactPlant's period records.
class NativeContactPlant {
 public:
  // params: a ContactParameters (dsc_framework.physics.contact).
  NativeContactPlant(const pinocchio::Model &model, bp::object params) : step_(model, constants_from(model, params)) {}

  // Put robot and box at (q, v) (the whole system's), the box on its support.
  void reset(bp::object q_obj, bp::object v_obj) {
    const pinocchio::Model &m = step_.model();
    step_.reset(copy_array(q_obj, m.nq, "q"), copy_array(v_obj, m.nv, "v"));
  }

  bp::list q() const { return to_list(step_.q().data(), static_cast<int>(step_.q().size())); }
  bp::list v() const { return to_list(step_.v().data(), static_cast<int>(step_.v().size())); }
  bool supported() const { return step_.supported(); }

  // The constants read from the ContactParameters (what the plant steps with), by their names there.
  bp::dict settings() const {
    const ContactConstants &c = step_.constants();
    bp::dict d;
    d["nq_robot"] = c.nq_robot;
    d["nv_robot"] = c.nv_robot;
    d["box_joint"] = static_cast<int>(c.box_joint);
    d["tip_joints"] = bp::make_tuple(static_cast<int>(c.tip_joints[0]), static_cast<int>(c.tip_joints[1]));
    d["tip_frames"] = bp::make_tuple(static_cast<int>(c.tip_frames[0]), static_cast<int>(c.tip_frames[1]));
    bp::list faces, offsets, corners, solvers;
    for (int i = 0; i < 2; ++i) {
      const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> R = c.face_R[i];
      faces.append(to_list(R.data(), 9));
    }
    for (const Vec2 &o : c.offsets) offsets.append(to_list(o.data(), 2));
    for (const Vec3 &x : c.support_points) corners.append(to_list(x.data(), 3));
    for (int k : c.solvers) solvers.append(k);
    d["face_rotations"] = faces;
    d["offsets"] = offsets;
    d["support_points"] = corners;
    d["size"] = to_list(c.size.data(), 3);
    d["damping"] = to_list(c.damping.data(), static_cast<int>(c.damping.size()));
    d["solvers"] = bp::tuple(solvers);
    d["mu"] = c.mu;
    d["support_mu"] = c.support_mu;
    d["carried_weight"] = c.carried_weight;
    d["baumgarte"] = c.baumgarte;
    d["correction_speed"] = c.correction_speed;
    d["step"] = c.step;
    d["stick_steps"] = c.stick_steps;
    d["tolerance"] = c.tolerance;
    d["max_iterations"] = c.max_iterations;
    d["max_unconverged"] = c.max_unconverged;
    d["grasp_start"] = c.grasp_start;
    d["release_window"] = c.release_window;
    d["initial_twist"] = c.has_twist ? bp::object(to_list(c.initial_twist.data(), 6)) : bp::object();
    d["stick_speed"] = c.stick_speed;
    d["cone_edge"] = c.cone_edge;
    return d;
  }

  double fail_time() const { return fail_.time; }
  double fail_residual() const { return fail_.residual; }
  int fail_streak() const { return fail_.streak; }

  // twin_period: ContactPlant.advance's period of n steps from t0, W (n, nv_robot).
  // Returns None when the solver gave up (fail_* say when), else the record's numbers.
  bp::object period(double t0, int n, bp::object u_obj, bp::object W_obj) {
    const int nvr = step_.constants().nv_robot;
    const Vec u = copy_array(u_obj, nvr, "u"), W = copy_array(W_obj, static_cast<Py_ssize_t>(n) * nvr, "W");
    SolveStats stats;
    StepOutputs out;
    try {
      step_.period(t0, n, u.data(), W.data(), stats, out);
    } catch (const ContactUnconverged &fail) {
      fail_ = fail;
      return bp::object();
    }
    Row row;
    fill(stats, out, row);
    bp::dict d;
    d["position"] = to_list(row.position.data(), 3);
    d["quaternion"] = to_list(row.quaternion.data(), 4);
    d["twist"] = to_list(row.twist.data(), 6);
    d["normal"] = to_list(out.normal.data(), 2);
    const Eigen::Matrix<double, 2, 3, Eigen::RowMajor> ft = out.tangential;
    d["tangential"] = to_list(ft.data(), 6);
    d["friction_use"] = to_list(row.use.data(), 2);
    d["slip_speed"] = to_list(out.slip.data(), 2);
    d["states"] = bp::make_tuple(row.states[0], row.states[1]);
    d["violation"] = row.violation;
    d["support_force"] = out.support_force;
    d["iterations"] = stats.iterations;
    d["residual"] = stats.residual;
    d["unconverged"] = stats.unconverged;
    d["steps"] = stats.steps;
    d["retaken"] = stats.retaken;
    d["supported"] = step_.supported();
    return d;
  }

  // run: a ContactRun (dsc_framework.simulation.contact_stepper): the tick times,
  // the disturbance at each step's start from the first tick on, the records
  // and the signal arrays (float64) to fill.
  void bind(bp::object run) {
    const ContactConstants &k = step_.constants();
    const Py_ssize_t nqr = k.nq_robot, nvr = k.nv_robot;
    times_.bind(run.attr("times"), -1, "times", false);
    N_ = static_cast<int>(times_.size);
    first_ = bp::extract<int>(run.attr("first_tick"));
    steps_ = bp::extract<int>(run.attr("steps"));
    if (N_ < 2 || first_ < 0 || first_ >= N_ || steps_ < 1) throw std::invalid_argument("contact run: bad ticks");
    const Py_ssize_t rows = N_ - 1 - first_;
    W_.bind(run.attr("W"), rows * steps_ * nvr, "W", false);
    rec_q_.bind(run.attr("q"), N_ * nqr, "q", true);
    rec_v_.bind(run.attr("v"), N_ * nvr, "v", true);
    tips_.clear();
    const bp::object frames = run.attr("tool_frames");
    for (bp::ssize_t i = 0; i < bp::len(frames); ++i) {
      const int fid = bp::extract<int>(frames[i]);
      if (fid < 0 || fid >= static_cast<int>(step_.model().nframes)) throw std::invalid_argument("tip frame index out of range");
      tips_.push_back(static_cast<pinocchio::FrameIndex>(fid));
    }
    rec_tips_.bind(run.attr("tips"), N_ * static_cast<Py_ssize_t>(tips_.size()) * 3, "tips", true);
    rec_fc_.bind(run.attr("contact_forces"), N_ * 6, "contact_forces", true);
    rec_use_.bind(run.attr("friction_use"), N_ * 2, "friction_use", true);
    const bp::object s = run.attr("signals");
    const char *names[] = {"load_position",     "load_quaternion", "load_twist",      "contact_normal",
                           "contact_tangential", "contact_slip_speed", "contact_state", "contact_violation",
                           "solver_iterations", "solver_residual", "load_supported",  "support_force",
                           "contact_steps"};
    const int widths[] = {3, 4, 6, 2, 2, 2, 2, 1, 1, 1, 1, 1, 1};
    for (int i = 0; i < kSignals; ++i)
      sig_[i].bind(s[names[i]], N_ * static_cast<Py_ssize_t>(widths[i]), names[i], true);
  }

  void unbind() {
    for (auto *b : {&times_, &W_, &rec_q_, &rec_v_, &rec_tips_, &rec_fc_, &rec_use_}) b->release();
    for (auto &b : sig_) b.release();
    N_ = 0;
  }

  // ContactStepper.advance for tick k >= the first tick: the tool frames at q_k,
  // then one period into row k+1. Returns 0, or 1 when the solver gave up (fail_*).
  int advance(int k, bp::object u_obj) {
    if (k < first_ || k >= N_) throw std::invalid_argument("tick index out of range (bind the run first)");
    const ContactConstants &c = step_.constants();
    const int nqr = c.nq_robot, nvr = c.nv_robot;
    u_.bind(u_obj, nvr, "u", false);
    un_ = VecMap(u_.data, nvr);
    u_.release();
    return period_from(k);
  }

  // advance with the torque as nv_robot numbers (the compiled loop's call, loop.hpp).
  int tick(int k, const double *u) {
    if (k < first_ || k >= N_) throw std::invalid_argument("tick index out of range (bind the run first)");
    un_ = CVecMap(u, step_.constants().nv_robot);
    return period_from(k);
  }

 private:
  int period_from(int k) {
    const ContactConstants &c = step_.constants();
    const int nqr = c.nq_robot, nvr = c.nv_robot;
    if (!tips_.empty()) {
      pinocchio::Data &d = step_.data();
      pinocchio::forwardKinematics(step_.model(), d, step_.q());
      double *out = rec_tips_.data + static_cast<Py_ssize_t>(k) * tips_.size() * 3;
      for (std::size_t i = 0; i < tips_.size(); ++i) {
        const Vec3 p = pinocchio::updateFramePlacement(step_.model(), d, tips_[i]).translation();
        for (int j = 0; j < 3; ++j) out[3 * i + j] = p[j];
      }
    }
    if (k + 1 == N_) return 0;
    SolveStats stats;
    StepOutputs out;
    try {
      step_.period(times_.data[k], steps_, un_.data(),
                   W_.data + static_cast<Py_ssize_t>(k - first_) * steps_ * nvr, stats, out);
    } catch (const ContactUnconverged &fail) {
      fail_ = fail;
      return 1;
    }
    VecMap(rec_q_.data + static_cast<Py_ssize_t>(k + 1) * nqr, nqr) = step_.q().head(nqr);
    VecMap(rec_v_.data + static_cast<Py_ssize_t>(k + 1) * nvr, nvr) = step_.v().head(nvr);
    Row row;
    fill(stats, out, row);
    store(k + 1, stats, out, row);
    return 0;
  }

 private:
  // ContactPlant._outputs of a period's last step.
  struct Row {
    Vec3 position;
    Eigen::Vector4d quaternion;
    Eigen::Matrix<double, 6, 1> twist;
    Eigen::Vector2d tn, use;
    int states[2];
    double violation;
  };

  void fill(const SolveStats &, const StepOutputs &out, Row &row) const {
    const ContactConstants &c = step_.constants();
    const Vec &q = step_.q();
    row.position = q.segment<3>(c.nq_robot);
    row.quaternion = q.segment<4>(c.nq_robot + 3);
    row.twist = step_.load_twist();
    double depth = 0.0;
    for (int i = 0; i < 2; ++i) {
      row.tn[i] = out.tangential.row(i).norm();
      row.use[i] = out.normal[i] > 0 ? row.tn[i] / (c.mu * std::max(out.normal[i], 1e-300)) : 0.0;
      if (out.lost[i]) {
        row.states[i] = STATE_LOST;
      } else {
        row.states[i] = out.normal[i] <= 1e-6 ? STATE_OPEN : (out.sliding[i] ? STATE_SLIP : STATE_STICK);
        depth = std::max(depth, -out.gaps[i]);
      }
    }
    row.violation = depth;
  }

  // ContactStepper._store: the signals' row and the forces the load applies to the tips.
  void store(int r, const SolveStats &stats, const StepOutputs &out, const Row &row) {
    auto put = [&](int i, int width, const double *x) {
      for (int j = 0; j < width; ++j) sig_[i].data[static_cast<Py_ssize_t>(r) * width + j] = x[j];
    };
    put(0, 3, row.position.data());
    put(1, 4, row.quaternion.data());
    put(2, 6, row.twist.data());
    put(3, 2, out.normal.data());
    put(4, 2, row.tn.data());
    put(5, 2, out.slip.data());
    const double states[2] = {static_cast<double>(row.states[0]), static_cast<double>(row.states[1])};
    put(6, 2, states);
    sig_[7].data[r] = row.violation;
    sig_[8].data[r] = stats.iterations;
    sig_[9].data[r] = stats.residual;
    sig_[10].data[r] = step_.supported() ? 1.0 : 0.0;
    sig_[11].data[r] = out.support_force;
    sig_[12].data[r] = stats.steps;
    const Vec3 e1 = Eigen::Quaterniond(row.quaternion[3], row.quaternion[0], row.quaternion[1], row.quaternion[2])
                        .toRotationMatrix()
                        .col(0);
    double *fc = rec_fc_.data + static_cast<Py_ssize_t>(r) * 6;
    for (int i = 0; i < 2; ++i) {
      const double sign = i == 0 ? 1.0 : -1.0;
      const Vec3 on_box = (-sign * out.normal[i]) * e1 + out.tangential.row(i).transpose();
      for (int j = 0; j < 3; ++j) fc[3 * i + j] = -on_box[j];
      rec_use_.data[2 * r + i] = row.use[i];
    }
  }

  static ContactConstants constants_from(const pinocchio::Model &model, const bp::object &p) {
    ContactConstants c;
    c.nq_robot = bp::extract<int>(p.attr("nq_robot"));
    c.nv_robot = bp::extract<int>(p.attr("nv_robot"));
    const int nj = static_cast<int>(model.njoints), nf = static_cast<int>(model.nframes);
    auto joint = [&](const bp::object &o) {
      const int j = bp::extract<int>(o);
      if (j <= 0 || j >= nj) throw std::invalid_argument("contact plant: joint index out of range");
      return static_cast<pinocchio::JointIndex>(j);
    };
    c.box_joint = joint(p.attr("box_joint"));
    for (int i = 0; i < 2; ++i) {
      c.tip_joints[i] = joint(p.attr("tip_joints")[i]);
      const int f = bp::extract<int>(p.attr("tip_frames")[i]);
      if (f < 0 || f >= nf) throw std::invalid_argument("contact plant: frame index out of range");
      c.tip_frames[i] = static_cast<pinocchio::FrameIndex>(f);
    }
    const Vec R = copy_array(p.attr("face_rotations"), 18, "face_rotations");
    const Vec S = copy_array(p.attr("support_points"), 12, "support_points");
    for (int j = 0; j < 4; ++j) c.support_points.emplace_back(S.segment<3>(3 * j));
    c.support_mu = bp::extract<double>(p.attr("support_mu"));
    c.carried_weight = bp::extract<double>(p.attr("carried_weight"));
    for (int i = 0; i < 2; ++i)
      c.face_R[i] = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(R.data() + 9 * i);
    Buffer off;
    off.bind(p.attr("offsets"), -1, "offsets", false);
    if (off.size < 2 || off.size % 2) throw std::invalid_argument("offsets: expected (points, 2)");
    for (Py_ssize_t i = 0; i < off.size / 2; ++i) c.offsets.emplace_back(off.data[2 * i], off.data[2 * i + 1]);
    c.size = copy_array(p.attr("size"), 3, "size");
    c.mu = bp::extract<double>(p.attr("mu"));
    c.baumgarte = bp::extract<double>(p.attr("baumgarte"));
    c.correction_speed = bp::extract<double>(p.attr("correction_speed"));
    c.step = bp::extract<double>(p.attr("step"));
    c.stick_steps = bp::extract<int>(p.attr("stick_steps"));
    if (c.stick_steps < 1) throw std::invalid_argument("contact plant: stick_steps must be >= 1");
    c.damping = copy_array(p.attr("damping"), model.nv, "damping");
    const bp::object order = p.attr("solvers");
    for (bp::ssize_t i = 0; i < bp::len(order); ++i) c.solvers.push_back(bp::extract<int>(order[i]));
    c.tolerance = bp::extract<double>(p.attr("tolerance"));
    c.max_iterations = bp::extract<int>(p.attr("max_iterations"));
    c.max_unconverged = bp::extract<int>(p.attr("max_unconverged"));
    c.grasp_start = bp::extract<double>(p.attr("grasp_start"));
    c.release_window = bp::extract<double>(p.attr("release_window"));
    c.stick_speed = bp::extract<double>(p.attr("stick_speed"));
    c.cone_edge = bp::extract<double>(p.attr("cone_edge"));
    const bp::object tw = p.attr("initial_twist");
    c.has_twist = !tw.is_none();
    if (c.has_twist) c.initial_twist = copy_array(tw, 6, "initial_twist");
    if (c.nq_robot + 7 != model.nq || c.nv_robot + 6 != model.nv)
      throw std::invalid_argument("contact plant: the model is not the robot plus a free-flying box");
    return c;
  }

  ContactStep step_;
  ContactUnconverged fail_{0.0, 0.0, 0};
  int N_ = 0, first_ = 0, steps_ = 1;
  Buffer times_, W_, rec_q_, rec_v_, rec_tips_, rec_fc_, rec_use_, u_;
  static constexpr int kSignals = 13;  // ContactStepper's SIGNALS
  Buffer sig_[kSignals];
  std::vector<pinocchio::FrameIndex> tips_;
  Vec un_;
};

// ---------------------------------------------------------------- the twin-test hooks
bp::tuple twin_forces(bp::object law, bp::object a) {
  return forces_tuple(forces_of(law_from(law), copy_array(a, 3, "a_load")));
}

bp::tuple twin_solve_coupled(bp::object law_obj, bp::object a0, bp::object G1, bp::object G2, double first) {
  const GraspLaw law = law_from(law_obj);
  const Vec g1 = copy_array(G1, 9, "G1"), g2 = copy_array(G2, 9, "G2");
  const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> m1 = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(g1.data());
  const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> m2 = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(g2.data());
  try {
    const Forces f = solve_coupled(law, copy_array(a0, 3, "a0"), Mat3(m1), Mat3(m2), first);
    return bp::make_tuple(static_cast<int>(STATUS_OK), 0.0, forces_tuple(f));
  } catch (const GraspFailure &fail) {
    return bp::make_tuple(fail.code, fail.loop_gain, bp::object());
  }
}

bp::tuple twin_rk4_step(const pinocchio::Model &model, bp::object params, bp::object q, bp::object v, bp::object u,
                        bp::object W, double h, bool held, bp::object ref) {
  NativePlant plant(model, params);
  return plant.twin_step(q, v, u, W, h, held, ref);
}

bp::list twin_inverse_dynamics(const pinocchio::Model &model, bp::object params, bp::object q, bp::object v,
                               bp::object a, bp::object hat) {
  NativeInverseDynamics idyn(model, params);
  return idyn.twin(q, v, a, hat);
}

}  // namespace

#include "loop.hpp"  // the compiled loop and the controllers' twins (after the classes it drives)

BOOST_PYTHON_MODULE(_dsc_native) {
  bp::scope().attr("STATUS_OK") = static_cast<int>(STATUS_OK);
  bp::scope().attr("STATUS_GRASP_UNBOUNDED") = static_cast<int>(STATUS_GRASP_UNBOUNDED);
  bp::scope().attr("STATUS_GRASP_SINGULAR") = static_cast<int>(STATUS_GRASP_SINGULAR);
  bp::class_<NativeInverseDynamics, boost::noncopyable>("NativeInverseDynamics",
                                                        bp::init<const pinocchio::Model &, bp::object>())
      .def("bind", &NativeInverseDynamics::bind)
      .def("unbind", &NativeInverseDynamics::unbind)
      .def("torque", &NativeInverseDynamics::torque);
  bp::class_<NativePlant, boost::noncopyable>("NativePlant", bp::init<const pinocchio::Model &, bp::object>())
      .add_property("nq", &NativePlant::nq)
      .add_property("nv", &NativePlant::nv)
      .add_property("loop_gain", &NativePlant::loop_gain)
      .def("bind", &NativePlant::bind)
      .def("unbind", &NativePlant::unbind)
      .def("advance", &NativePlant::advance);
  bp::class_<NativeContactPlant, boost::noncopyable>("NativeContactPlant",
                                                     bp::init<const pinocchio::Model &, bp::object>())
      .add_property("q", &NativeContactPlant::q)
      .add_property("v", &NativeContactPlant::v)
      .add_property("supported", &NativeContactPlant::supported)
      .add_property("fail_time", &NativeContactPlant::fail_time)
      .add_property("fail_residual", &NativeContactPlant::fail_residual)
      .add_property("fail_streak", &NativeContactPlant::fail_streak)
      .def("settings", &NativeContactPlant::settings)
      .def("reset", &NativeContactPlant::reset)
      .def("period", &NativeContactPlant::period)
      .def("bind", &NativeContactPlant::bind)
      .def("unbind", &NativeContactPlant::unbind)
      .def("advance", &NativeContactPlant::advance);
  bp::def("twin_forces", &twin_forces);
  bp::def("twin_solve_coupled", &twin_solve_coupled);
  bp::def("twin_rk4_step", &twin_rk4_step);
  bp::def("twin_inverse_dynamics", &twin_inverse_dynamics);
  def_compiled_loop();
}
