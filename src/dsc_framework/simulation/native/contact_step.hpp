// The contact plant's step (contact.hpp's ContactStep) behind a pointer, as
// the unit that binds it to Python (contact_plant.cpp) sees it: that unit then
// needs neither Pinocchio's algorithms nor its constraint solvers, which only
// contact_step.cpp compiles (dsc_framework.simulation.native; our design
// choice: the two units compile in parallel, each in less time and memory than
// the one they replace).
#pragma once

#include <pinocchio/multibody/fwd.hpp>

#include "contact_types.hpp"

#include <memory>
#include <vector>

namespace dsc {

class ContactStep;  // contact.hpp

class ContactStepHandle {
 public:
  ContactStepHandle(const pinocchio::Model &model, ContactConstants constants);
  ~ContactStepHandle();
  ContactStepHandle(const ContactStepHandle &) = delete;
  ContactStepHandle &operator=(const ContactStepHandle &) = delete;

  // ContactStep's, one for one.
  void reset(const Vec &q, const Vec &v);
  void period(double t0, int n, const double *u, const double *W, SolveStats &stats, StepOutputs &out);
  const Vec &q() const;
  const Vec &v() const;
  bool supported() const;
  const ContactConstants &constants() const;
  Eigen::Matrix<double, 6, 1> load_twist() const;
  const pinocchio::Model &model() const;

  // The frames' positions at q (world axes, 3 numbers each) into out.
  void frame_positions(const std::vector<FrameIndex> &frames, double *out);

 private:
  std::unique_ptr<ContactStep> step_;
};

}  // namespace dsc
