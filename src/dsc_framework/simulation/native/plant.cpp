// The RK4 plant of dsc_framework's native engine: one control period of the
// sampled-data loop (dsc_framework.simulation) per call.
//
// Each law is written once, on Pinocchio's C++ API, with the formulas of the
// Python engine (dsc_framework.simulation.python_plant) in the same order: the
// grasp's force law, its coupled solve and the inverse dynamics in laws.hpp, and here
//   * NativePlant::accel: eq. 8, M q'' + C q' + G + B q' = u + J^T F - W, by ABA;
//   * NativePlant::rk4_step: one classical RK4 step with the torque held
//     (zero-order hold), the disturbance at every stage's time (tabulated by the caller);
//   * NativeInverseDynamics: the controllers' shared inverse dynamics, one tick per call.
// The twin_* functions expose each law to the tests (tests/simulation/test_native_twins.py),
// which compare them with the Python engine's on random states.
// Parameters arrive as named Python objects (PlantParameters, GraspLaw, RunTables,
// Records of dsc_framework.simulation.stepper), read once by attribute name.
// Grasp failures come back as a status code (STATUS_*) with the loop gain.
// One translation unit of the native module (module.cpp; our design choice).

#include "pinocchio_model.hpp"

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "bindings.hpp"
#include "grasp_frames.hpp"
#include "laws.hpp"
#include "model_arg.hpp"
#include "tick_plant.hpp"

namespace {

using namespace dsc;
using namespace dsc::py;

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

class NativePlant : public TickPlant {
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
  int tick(int k, const double *u) override {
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

// The compiled loop finds this plant inside the Python object it is given (tick_plant.hpp).
TickPlant *native_plant_of(PyObject *obj) {
  bp::extract<NativePlant &> plant(obj);
  return plant.check() ? &plant() : nullptr;
}
const TickPlantRegistered native_plant_registered(&native_plant_of);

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

// model_arg.hpp: for the units that bind a class taking a model without its header.
const pinocchio::Model &dsc::py::model_from(const bp::object &obj) {
  bp::extract<const pinocchio::Model &> model(obj);
  if (!model.check()) {
    const std::string type = bp::extract<std::string>(obj.attr("__class__").attr("__name__"));
    PyErr_SetString(PyExc_TypeError, ("expected a pinocchio.Model, got " + type).c_str());
    bp::throw_error_already_set();
  }
  return model();
}

dsc::py::ModelSizes dsc::py::sizes_of(const pinocchio::Model &model) {
  return {model.nq, model.nv, static_cast<int>(model.njoints), static_cast<int>(model.nframes)};
}

DSC_NATIVE_EXPORTS(plant) {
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
  bp::def("twin_forces", &twin_forces);
  bp::def("twin_solve_coupled", &twin_solve_coupled);
  bp::def("twin_rk4_step", &twin_rk4_step);
  bp::def("twin_inverse_dynamics", &twin_inverse_dynamics);
}
