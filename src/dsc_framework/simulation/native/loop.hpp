// The compiled sampled-data loop: dsc_framework.simulation.loop's tick loop
// (_tick_loop) for a controller with a compiled twin (controllers.hpp), many
// ticks per call. Per tick, in the Python loop's order: the divergence test
// (|v|^2 >= max_velocity^2 or q.q non-finite, from tick 1 on), the controller's
// law (outer law + the shared inverse dynamics of laws.hpp, or its own torque),
// its finiteness checks, advance, lyapunov and signals, the saturation, and the
// plant's period (NativePlant or NativeContactPlant, through TickPlant::tick()).
// A run stops at the first failure and says which (Outcome); the Python side
// (loop._compiled_ticks) makes the same exceptions and messages as its own loop.
// Also the twin hooks of the laws (TwinLaw, for tests/simulation/test_native_laws.py).
// Included by loop.cpp (it uses Buffer, copy_array, to_list, frames_from and
// the TickPlant interface), bound by def_compiled_loop().
#pragma once

#include <chrono>
#include <memory>
#include <stdexcept>
#include <string>

#include "controllers.hpp"

namespace {

// Why the ticks stopped (dsc_framework.simulation.loop reads these values).
enum Outcome { LOOP_DONE = 0, LOOP_DIVERGED = 1, LOOP_BAD_ACCELERATION = 2, LOOP_BAD_TORQUE = 3, LOOP_PLANT = 4,
               LOOP_RAISED = 5 };

// The Python thread state released while the ticks run (they touch no Python object).
struct WithoutGil {
  PyThreadState *state;
  WithoutGil() : state(PyEval_SaveThread()) {}
  ~WithoutGil() { PyEval_RestoreThread(state); }
};

// A law's parameters: a dict of float64 arrays and numbers (Controller.native_law's).
struct LawParameters {
  const bp::dict &p;
  Vec vec(const char *name, Py_ssize_t n) const { return copy_array(bp::object(p[name]), n, name); }
  double num(const char *name) const { return bp::extract<double>(bp::object(p[name])); }
  Vec any(const char *name) const {  // an array of any size (an empty one: none)
    Buffer b;
    b.bind(bp::object(p[name]), -1, name, false);
    return CVecMap(b.data, b.size);
  }
  RbfDscLaw::Weights matrix(const char *name, Py_ssize_t cols) const {
    Buffer b;
    b.bind(bp::object(p[name]), -1, name, false);
    if (cols <= 0 || b.size % cols) throw std::invalid_argument(std::string(name) + ": expected rows of " + std::to_string(cols));
    return Eigen::Map<const RbfDscLaw::Weights>(b.data, b.size / cols, cols);
  }
};

// The twin of a Controller.native_law() (kind, parameters) on the controller's model.
std::unique_ptr<ControllerLaw> make_law(const std::string &kind, const bp::dict &params, const pinocchio::Model &model,
                                        pinocchio::Data &data, const Vec &damping, const pinocchio::FrameIndex *grasp) {
  const LawParameters p{params};
  const Py_ssize_t nv = model.nv;
  auto dsc_law = [&]() {
    return DscLaw(model, data, p.vec("c1", nv), p.vec("c2", nv), p.vec("tau_f", nv), p.vec("decay", nv), p.num("dt"),
                  p.num("euler") != 0.0, p.any("x2d"));
  };
  if (kind == "dsc") return std::make_unique<DscLaw>(dsc_law());
  if (kind == "rbf_dsc") {
    const Py_ssize_t dim = 3 * nv + model.nq;
    RbfDscLaw::Weights centres = p.matrix("centres", dim), weights = p.matrix("weights", nv);
    if (centres.rows() != weights.rows()) throw std::invalid_argument("rbf_dsc: centres and weights disagree on the nodes");
    return std::make_unique<RbfDscLaw>(dsc_law(), p.vec("gamma", nv), p.vec("sigma", nv), std::move(centres),
                                       p.num("inv_b2"), std::move(weights));
  }
  if (kind == "smc") return std::make_unique<SmcLaw>(model, data, p.vec("lam", nv), p.vec("k", nv), p.vec("phi", nv));
  if (kind == "ctc") return std::make_unique<CtcLaw>(model, data, p.vec("kp", nv), p.vec("kd", nv));
  if (kind == "adaptive") {
    const Vec theta = p.vec("theta_hat", 10 * (static_cast<Py_ssize_t>(model.njoints) - 1));
    return std::make_unique<AdaptiveLaw>(model, data, p.vec("lam", nv), p.vec("kd", nv), p.num("gamma"), p.num("dt"),
                                         damping, grasp, theta, p.num("load_scale"));
  }
  throw std::invalid_argument("no compiled law of kind '" + kind + "' (valid: dsc, rbf_dsc, smc, ctc, adaptive)");
}

bp::dict named_dict(const Named &named) {
  bp::dict d;
  for (const auto &item : named) d[item.first] = to_list(item.second.data(), static_cast<int>(item.second.size()));
  return d;
}

// A controller's law and the shared inverse dynamics on the controller's own model.
class LawRunner {
 public:
  // params: the controller model's damping and the frames of the expected load forces
  // (a PlantParameters); kind, law: Controller.native_law().
  LawRunner(const pinocchio::Model &model, bp::object params, const std::string &kind, bp::dict law)
      : model_(model), data_(model_) {
    damping_ = copy_array(params.attr("damping"), model_.nv, "damping");
    grasp_ = frames_from(params, model_, frames_[0], frames_[1]);
    law_ = make_law(kind, law, model_, data_, damping_, grasp_ ? frames_ : nullptr);
    J6_.setZero(6, model_.nv);
  }

  // The torque of one tick into tau: the outer law through the inverse dynamics
  // (tau = RNEA + B v - sum J^T F_hat, eq. 8 solved for u; laws.hpp), or the
  // law's own. Returns LOOP_DONE, or which output was not finite (bad: it).
  int torque(const Tick &t, Eigen::Ref<Vec> tau, Vec &bad) {
    const int nq = model_.nq, nv = model_.nv;
    if (law_->composes()) {
      a_.resize(nv);
      law_->outer_law(t, a_);
      if (!a_.allFinite()) {
        bad = a_;
        return LOOP_BAD_ACCELERATION;
      }
      inverse_dynamics(model_, data_, damping_, CRef(CVecMap(t.q, nq)), CRef(CVecMap(t.v, nv)), CRef(a_), frames_,
                       grasp_ ? t.hat : nullptr, J6_, tau);
    } else {
      law_->torque(t, tau);
    }
    if (!tau.allFinite()) {
      bad = tau;
      return LOOP_BAD_TORQUE;
    }
    return LOOP_DONE;
  }

  ControllerLaw &law() { return *law_; }
  const ControllerLaw &law() const { return *law_; }
  const pinocchio::Model &model() const { return model_; }
  bool grasp() const { return grasp_; }

 private:
  pinocchio::Model model_;
  pinocchio::Data data_;
  Vec damping_, a_;
  bool grasp_ = false;
  pinocchio::FrameIndex frames_[2] = {0, 0};
  std::unique_ptr<ControllerLaw> law_;
  Matrix6x J6_;
};

// The loop over a run's ticks (loop._compiled_ticks drives it, a few calls per run).
class CompiledLoop {
 public:
  CompiledLoop(const pinocchio::Model &model, bp::object params, const std::string &kind, bp::dict law)
      : runner_(model, params, kind, law) {}

  // run: a CompiledRun (dsc_framework.simulation.loop): the expected load forces
  // (hat_held, hat_forces), the references (q_ref, v_ref, a_ref), the records
  // (q, v, tau), lyapunov (N,), the applied torque u and its limit (None
  // without torque limits), the signals (N, law's signal size) or None.
  void bind(bp::object run) {
    unbind();
    const pinocchio::Model &m = runner_.model();
    const Py_ssize_t nq = m.nq, nv = m.nv;
    held_.bind(run.attr("hat_held"), -1, "hat_held", false);
    N_ = static_cast<int>(held_.size);
    if (N_ < 2) throw std::invalid_argument("compiled loop: a run needs at least two ticks");
    hat_.bind(run.attr("hat_forces"), N_ * 6, "hat_forces", false);
    q_ref_.bind(run.attr("q_ref"), N_ * nq, "q_ref", false);
    v_ref_.bind(run.attr("v_ref"), N_ * nv, "v_ref", false);
    a_ref_.bind(run.attr("a_ref"), N_ * nv, "a_ref", false);
    q_.bind(run.attr("q"), N_ * nq, "q", true);
    v_.bind(run.attr("v"), N_ * nv, "v", true);
    tau_.bind(run.attr("tau"), N_ * nv, "tau", true);
    V_.bind(run.attr("lyapunov"), N_, "lyapunov", true);
    const bp::object u = run.attr("u");
    limited_ = !u.is_none();
    if (limited_) {
      u_.bind(u, N_ * nv, "u", true);
      limit_ = copy_array(run.attr("limit"), nv, "limit");
    }
    signal_size_ = runner_.law().signal_size();
    const bp::object s = run.attr("signals");
    if (signal_size_ > 0) {
      if (s.is_none()) throw std::invalid_argument("compiled loop: this law records signals; give their array");
      signals_.bind(s, static_cast<Py_ssize_t>(N_) * signal_size_, "signals", true);
    }
    law_s_ = plant_s_ = 0.0;
    bound_ = true;
  }

  void unbind() {
    for (auto *b : {&held_, &hat_, &q_ref_, &v_ref_, &a_ref_, &q_, &v_, &tau_, &V_, &u_, &signals_}) b->release();
    bound_ = false;
    N_ = 0;
  }

  // Ticks k0 .. k1-1 with the plant (a bound NativePlant or NativeContactPlant) and
  // the divergence bound max_v2 = max_velocity^2. Returns (the tick reached, its
  // Outcome, the plant's status code there); the tick reached is k1 when all went well.
  bp::tuple run(int k0, int k1, bp::object plant, double max_v2) {
    if (!bound_) throw std::invalid_argument("compiled loop: bind the run first");
    if (k0 < 0 || k1 > N_ || k0 > k1) throw std::invalid_argument("compiled loop: tick range out of the run");
    TickPlant *p = tick_plant_of(plant.ptr());
    if (p == nullptr) throw std::invalid_argument("compiled loop: the plant must be a NativePlant or a NativeContactPlant");
    return ticks(*p, k0, k1, max_v2);
  }

  // The non-finite acceleration or torque of a LOOP_BAD_* tick; the message of a LOOP_RAISED one.
  bp::list bad_output() const { return to_list(bad_.data(), static_cast<int>(bad_.size())); }
  std::string message() const { return message_; }
  bp::dict state() const { return named_dict(runner_.law().state()); }
  // The time [s] spent since bind() in the controller's law (torque, checks, advance,
  // lyapunov, signals) and in the plant's periods (the rest of a tick is the loop's own).
  bp::tuple timings() const { return bp::make_tuple(law_s_, plant_s_); }

 private:
  using Clock = std::chrono::steady_clock;
  static double seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

  bp::tuple ticks(TickPlant &plant, int k0, int k1, double max_v2) {
    int k = k0, outcome = LOOP_DONE, code = 0;
    {
      WithoutGil released;
      outcome = loop(plant, k, k1, max_v2, code);
    }
    return bp::make_tuple(k, outcome, code);
  }

  int loop(TickPlant &plant, int &k, int k1, double max_v2, int &code) {
    const pinocchio::Model &m = runner_.model();
    const int nq = m.nq, nv = m.nv;
    ControllerLaw &law = runner_.law();
    const bool grasp = runner_.grasp();
    for (; k < k1; ++k) {
      const double *q = q_.data + static_cast<Py_ssize_t>(k) * nq, *v = v_.data + static_cast<Py_ssize_t>(k) * nv;
      // Divergence (of the step that led here): a non-finite state or |v| above the limit.
      if (k && !(CVecMap(v, nv).squaredNorm() < max_v2 && CVecMap(q, nq).squaredNorm() < INFINITY)) return LOOP_DIVERGED;
      const Tick t{q,
                   v,
                   q_ref_.data + static_cast<Py_ssize_t>(k) * nq,
                   v_ref_.data + static_cast<Py_ssize_t>(k) * nv,
                   a_ref_.data + static_cast<Py_ssize_t>(k) * nv,
                   grasp && held_.data[k] != 0.0 ? hat_.data + static_cast<Py_ssize_t>(k) * 6 : nullptr};
      VecMap tau(tau_.data + static_cast<Py_ssize_t>(k) * nv, nv);
      const Clock::time_point t0 = Clock::now();
      try {
        const int bad = runner_.torque(t, tau, bad_);
        if (bad != LOOP_DONE) return bad;
        law.advance(t, true);
        V_.data[k] = law.lyapunov();
        if (signal_size_ > 0) law.signals(signals_.data + static_cast<Py_ssize_t>(k) * signal_size_);
      } catch (const std::exception &exc) {
        message_ = exc.what();
        return LOOP_RAISED;
      }
      const Clock::time_point t1 = Clock::now();
      law_s_ += seconds(t0, t1);
      const double *u = tau.data();
      if (limited_) {  // the saturation: u = clip(tau, -limit, limit)
        VecMap applied(u_.data + static_cast<Py_ssize_t>(k) * nv, nv);
        applied = tau.cwiseMax(-limit_).cwiseMin(limit_);
        u = applied.data();
      }
      const Clock::time_point t2 = Clock::now();
      code = plant.tick(k, u);
      plant_s_ += seconds(t2, Clock::now());
      if (code != 0) return LOOP_PLANT;
    }
    return LOOP_DONE;
  }

  LawRunner runner_;
  Buffer held_, hat_, q_ref_, v_ref_, a_ref_, q_, v_, tau_, V_, u_, signals_;
  Vec limit_, bad_;
  bool bound_ = false, limited_ = false;
  int N_ = 0, signal_size_ = 0;
  std::string message_;
  double law_s_ = 0.0, plant_s_ = 0.0;
};

// A law alone, method by method (the twin tests): each call copies its inputs.
class TwinLaw {
 public:
  TwinLaw(const pinocchio::Model &model, bp::object params, const std::string &kind, bp::dict law)
      : runner_(model, params, kind, law) {}

  bp::list outer_law(bp::object q, bp::object v, bp::object q_ref, bp::object v_ref, bp::object a_ref) {
    const Inputs in(runner_.model(), q, v, q_ref, v_ref, a_ref, bp::object());
    Vec a = Vec::Zero(runner_.model().nv);
    runner_.law().outer_law(in.tick, a);
    return to_list(a.data(), static_cast<int>(a.size()));
  }

  // The tick's torque as the loop computes it; hat: the expected forces (2, 3), or empty: none.
  bp::list torque(bp::object q, bp::object v, bp::object q_ref, bp::object v_ref, bp::object a_ref, bp::object hat) {
    const Inputs in(runner_.model(), q, v, q_ref, v_ref, a_ref, hat);
    Vec tau = Vec::Zero(runner_.model().nv), bad;
    runner_.torque(in.tick, tau, bad);
    return to_list(tau.data(), static_cast<int>(tau.size()));
  }

  void advance(bp::object q, bp::object v, bp::object q_ref, bp::object v_ref, bp::object a_ref, bp::object hat) {
    const Inputs in(runner_.model(), q, v, q_ref, v_ref, a_ref, hat);
    runner_.law().advance(in.tick, false);
  }

  double lyapunov() const { return runner_.law().lyapunov(); }
  int signal_size() const { return runner_.law().signal_size(); }
  bp::list signals() const {
    Vec out(runner_.law().signal_size());
    runner_.law().signals(out.data());
    return to_list(out.data(), static_cast<int>(out.size()));
  }
  bp::dict state() const { return named_dict(runner_.law().state()); }

 private:
  struct Inputs {
    Vec q, v, q_ref, v_ref, a_ref, hat;
    Tick tick;
    Inputs(const pinocchio::Model &m, bp::object q_, bp::object v_, bp::object qr, bp::object vr, bp::object ar,
           bp::object hat_)
        : q(copy_array(q_, m.nq, "q")),
          v(copy_array(v_, m.nv, "v")),
          q_ref(copy_array(qr, m.nq, "q_ref")),
          v_ref(copy_array(vr, m.nv, "v_ref")),
          a_ref(copy_array(ar, m.nv, "a_ref")) {
      if (!hat_.is_none()) {
        Buffer b;
        b.bind(hat_, -1, "hat", false);
        if (b.size != 0 && b.size != 6) throw std::invalid_argument("hat: expected (2, 3) or empty");
        hat = CVecMap(b.data, b.size);
      }
      tick = Tick{q.data(), v.data(), q_ref.data(), v_ref.data(), a_ref.data(), hat.size() ? hat.data() : nullptr};
    }
  };

  LawRunner runner_;
};

void def_compiled_loop() {
  bp::scope().attr("LOOP_DONE") = static_cast<int>(LOOP_DONE);
  bp::scope().attr("LOOP_DIVERGED") = static_cast<int>(LOOP_DIVERGED);
  bp::scope().attr("LOOP_BAD_ACCELERATION") = static_cast<int>(LOOP_BAD_ACCELERATION);
  bp::scope().attr("LOOP_BAD_TORQUE") = static_cast<int>(LOOP_BAD_TORQUE);
  bp::scope().attr("LOOP_PLANT") = static_cast<int>(LOOP_PLANT);
  bp::scope().attr("LOOP_RAISED") = static_cast<int>(LOOP_RAISED);
  bp::class_<CompiledLoop, boost::noncopyable>(
      "CompiledLoop", bp::init<const pinocchio::Model &, bp::object, std::string, bp::dict>())
      .def("bind", &CompiledLoop::bind)
      .def("unbind", &CompiledLoop::unbind)
      .def("run", &CompiledLoop::run)
      .def("bad_output", &CompiledLoop::bad_output)
      .def("message", &CompiledLoop::message)
      .def("state", &CompiledLoop::state)
      .def("timings", &CompiledLoop::timings);
  bp::class_<TwinLaw, boost::noncopyable>("TwinLaw",
                                            bp::init<const pinocchio::Model &, bp::object, std::string, bp::dict>())
      .def("outer_law", &TwinLaw::outer_law)
      .def("torque", &TwinLaw::torque)
      .def("advance", &TwinLaw::advance)
      .def("lyapunov", &TwinLaw::lyapunov)
      .def("signals", &TwinLaw::signals)
      .add_property("signal_size", &TwinLaw::signal_size)
      .def("state", &TwinLaw::state);
}

}  // namespace
