// The plants the compiled loop (loop.hpp) drives, one control period per tick,
// seen from another translation unit: NativePlant (plant.cpp) and
// NativeContactPlant (contact_plant.cpp) derive from TickPlant, and each unit
// registers how to find its plant inside a Python object (the loop's run()
// receives the plant as Python passes it). Our design choice: the loop's unit
// (loop.cpp) then needs neither plant's headers.
#pragma once

#include <Python.h>

#include <vector>

namespace dsc {

struct TickPlant {
  virtual ~TickPlant() = default;
  // One control period from tick k with the applied torque u (the plant's
  // robot velocities): 0, or the plant's failure status.
  virtual int tick(int k, const double *u) = 0;
};

// A unit's finder: the plant held by a Python object, or nullptr.
using TickPlantOf = TickPlant *(*)(PyObject *);
inline std::vector<TickPlantOf> &tick_plant_finders() {
  static std::vector<TickPlantOf> finders;
  return finders;
}
struct TickPlantRegistered {
  explicit TickPlantRegistered(TickPlantOf of) { tick_plant_finders().push_back(of); }
};
inline TickPlant *tick_plant_of(PyObject *obj) {
  for (TickPlantOf of : tick_plant_finders())
    if (TickPlant *p = of(obj)) return p;
  return nullptr;
}

}  // namespace dsc
