// The two grasp frames of a parameter object (its attribute grasp_frames: None
// or (f1, f2)), read by the RK4 plant (plant.cpp) and the compiled loop's
// inverse dynamics (loop.hpp).
#pragma once

#include "pinocchio_model.hpp"

#include <stdexcept>

#include "bindings.hpp"

namespace dsc {
namespace py {

inline bool frames_from(const bp::object &params, const pinocchio::Model &model, pinocchio::FrameIndex &f1,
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

}  // namespace py
}  // namespace dsc
