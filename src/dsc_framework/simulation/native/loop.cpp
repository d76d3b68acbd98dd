// The compiled sampled-data loop of dsc_framework's native engine bound to
// Python (loop.hpp: the tick loop; controllers.hpp: the built-in controllers'
// compiled laws). It drives the plants of plant.cpp and contact_plant.cpp
// through their TickPlant interface (tick_plant.hpp), without their headers.
// One translation unit of the native module (module.cpp; our design choice).

#include "pinocchio_model.hpp"

#include "bindings.hpp"
#include "grasp_frames.hpp"
#include "laws.hpp"
#include "tick_plant.hpp"

namespace {
using namespace dsc;
using namespace dsc::py;
}  // namespace

#include "loop.hpp"

DSC_NATIVE_EXPORTS(loop) { def_compiled_loop(); }
