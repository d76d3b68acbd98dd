// The native module's registry (dsc_framework.simulation.native): each
// translation unit that binds classes registers a function that adds them,
// DSC_NATIVE_EXPORTS(unit) { bp::class_<...>(...); bp::def(...); }, and the
// module's init (module.cpp) runs them, so a new unit needs no line elsewhere
// in C++. The registrations run when the library is loaded, before the init.
// No Boost.Python here: module.cpp includes only this and module_init.
#pragma once

#include <map>
#include <string>

namespace dsc {
namespace py {

// A unit's exports by its name, run at import in the order of the names (one
// unit's classes never depend on another's).
using Exports = void (*)();
inline std::map<std::string, Exports> &exports() {
  static std::map<std::string, Exports> registry;
  return registry;
}
struct Registered {
  Registered(const char *name, Exports run) { exports()[name] = run; }
};

}  // namespace py
}  // namespace dsc

// The body runs inside the module's init, in the module's scope.
#define DSC_NATIVE_EXPORTS(unit)                                                          \
  static void dsc_native_exports_##unit();                                               \
  static const ::dsc::py::Registered dsc_native_registered_##unit(#unit, &dsc_native_exports_##unit); \
  static void dsc_native_exports_##unit()
