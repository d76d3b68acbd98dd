// The contact plant of dsc_framework's native engine bound to Python: the
// ContactStep of contact.hpp (ContactPlant's twin) over a run, one control
// period per call, its records and signals written in place.
// One translation unit of the native module (module.cpp; our design choice).
// The step itself is compiled in contact_step.cpp: this unit sees it through
// contact_step.hpp, without Pinocchio's algorithms and constraint solvers.

#include <Eigen/Geometry>

#include <algorithm>
#include <stdexcept>
#include <vector>

#include "bindings.hpp"
#include "contact_step.hpp"
#include "model_arg.hpp"
#include "tick_plant.hpp"

namespace {

using namespace dsc;
using namespace dsc::py;

// The contact plant over a run: ContactStepper's advance from the grasp tick on
// (dsc_framework.simulation.contact_stepper), with ContactPlant's period records.
class NativeContactPlant : public TickPlant {
 public:
  // params: a ContactParameters (dsc_framework.physics.contact).
  // model: the pinocchio.Model of the robot and the box (model_arg.hpp).
  NativeContactPlant(bp::object model, bp::object params) : NativeContactPlant(model_from(model), params) {}

  // Put robot and box at (q, v) (the whole system's), the box on its support.
  void reset(bp::object q_obj, bp::object v_obj) {
    const ModelSizes m = sizes_of(step_.model());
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
      if (fid < 0 || fid >= sizes_of(step_.model()).nframes) throw std::invalid_argument("tip frame index out of range");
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
    u_.bind(u_obj, step_.constants().nv_robot, "u", false);
    un_ = VecMap(u_.data, step_.constants().nv_robot);
    u_.release();
    return period_from(k);
  }

  // advance with the torque as nv_robot numbers (the compiled loop's call, loop.hpp).
  int tick(int k, const double *u) override {
    if (k < first_ || k >= N_) throw std::invalid_argument("tick index out of range (bind the run first)");
    un_ = CVecMap(u, step_.constants().nv_robot);
    return period_from(k);
  }

 private:
  int period_from(int k) {
    const ContactConstants &c = step_.constants();
    const int nqr = c.nq_robot, nvr = c.nv_robot;
    if (!tips_.empty()) step_.frame_positions(tips_, rec_tips_.data + static_cast<Py_ssize_t>(k) * tips_.size() * 3);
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

  // The model taken out of its Python object once (model_arg.hpp).
  NativeContactPlant(const pinocchio::Model &model, const bp::object &params)
      : step_(model, constants_from(sizes_of(model), params)) {}

  static ContactConstants constants_from(const ModelSizes &model, const bp::object &p) {
    ContactConstants c;
    c.nq_robot = bp::extract<int>(p.attr("nq_robot"));
    c.nv_robot = bp::extract<int>(p.attr("nv_robot"));
    const int nj = model.njoints, nf = model.nframes;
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

  ContactStepHandle step_;
  ContactUnconverged fail_{0.0, 0.0, 0};
  int N_ = 0, first_ = 0, steps_ = 1;
  Buffer times_, W_, rec_q_, rec_v_, rec_tips_, rec_fc_, rec_use_, u_;
  static constexpr int kSignals = 13;  // ContactStepper's SIGNALS
  Buffer sig_[kSignals];
  std::vector<pinocchio::FrameIndex> tips_;
  Vec un_;
};

// The compiled loop finds this plant inside the Python object it is given (tick_plant.hpp).
TickPlant *contact_plant_of(PyObject *obj) {
  bp::extract<NativeContactPlant &> plant(obj);
  return plant.check() ? &plant() : nullptr;
}
const TickPlantRegistered contact_plant_registered(&contact_plant_of);

}  // namespace

DSC_NATIVE_EXPORTS(contact_plant) {
  bp::class_<NativeContactPlant, boost::noncopyable>("NativeContactPlant",
                                                     bp::init<bp::object, bp::object>())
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
}
