// The contact plant's step (contact.hpp) compiled in its own translation unit,
// behind ContactStepHandle (contact_step.hpp) for the unit that binds it to
// Python (dsc_framework.simulation.native; our design choice).

#include "contact_step.hpp"

#include <pinocchio/algorithm/kinematics.hpp>

#include "contact.hpp"

namespace dsc {

ContactStepHandle::ContactStepHandle(const pinocchio::Model &model, ContactConstants constants)
    : step_(new ContactStep(model, std::move(constants))) {}
ContactStepHandle::~ContactStepHandle() = default;

void ContactStepHandle::reset(const Vec &q, const Vec &v) { step_->reset(q, v); }
void ContactStepHandle::period(double t0, int n, const double *u, const double *W, SolveStats &stats,
                               StepOutputs &out) {
  step_->period(t0, n, u, W, stats, out);
}
const Vec &ContactStepHandle::q() const { return step_->q(); }
const Vec &ContactStepHandle::v() const { return step_->v(); }
bool ContactStepHandle::supported() const { return step_->supported(); }
const ContactConstants &ContactStepHandle::constants() const { return step_->constants(); }
Eigen::Matrix<double, 6, 1> ContactStepHandle::load_twist() const { return step_->load_twist(); }
const pinocchio::Model &ContactStepHandle::model() const { return step_->model(); }

void ContactStepHandle::frame_positions(const std::vector<FrameIndex> &frames, double *out) {
  const pinocchio::Model &m = step_->model();
  pinocchio::Data &d = step_->data();
  pinocchio::forwardKinematics(m, d, step_->q());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const Vec3 p = pinocchio::updateFramePlacement(m, d, frames[i]).translation();
    for (int j = 0; j < 3; ++j) out[3 * i + j] = p[j];
  }
}

}  // namespace dsc
