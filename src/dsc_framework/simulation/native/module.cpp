// The native module of dsc_framework (_dsc_native): its init runs the exports
// every translation unit registered (registry.hpp), so a new unit adds its
// classes without a line here. Only Boost.Python's module_init is included:
// this unit compiles in a fraction of a second. Built and loaded by
// dsc_framework.simulation.native (our design choice).

#include <boost/python/module.hpp>

#include "registry.hpp"

BOOST_PYTHON_MODULE(_dsc_native) {
  for (const auto &unit : dsc::py::exports()) unit.second();
}
