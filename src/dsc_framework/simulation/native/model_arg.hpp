// A pinocchio.Model passed from Python, for a unit that binds a class taking
// one but does not include Pinocchio's model header (contact_plant.cpp):
// model_from and sizes_of are compiled in plant.cpp, which includes it (our
// design choice: without the header that unit compiles in 7 s instead of 11-12 s).
#pragma once

#include <pinocchio/multibody/fwd.hpp>

#include "bindings.hpp"

namespace dsc {
namespace py {

// The sizes of a model a unit without its header reads.
struct ModelSizes {
  int nq, nv, njoints, nframes;
};

// The model obj holds (a pinocchio.Model); a TypeError naming obj's type otherwise.
const pinocchio::Model &model_from(const bp::object &obj);
ModelSizes sizes_of(const pinocchio::Model &model);

}  // namespace py
}  // namespace dsc
