// The Python side shared by the native module's translation units that bind
// classes (dsc_framework.simulation.native): numpy arrays held while bound,
// copies and lists of float64 numbers; registry.hpp's DSC_NATIVE_EXPORTS adds
// a unit's classes and functions to the module.
//
// Each unit (plant.cpp, contact_plant.cpp, ...) is compiled on its own, in
// parallel with the others, and includes only the Pinocchio headers it uses;
// this header includes only Boost.Python and Eigen's core (our design choice:
// the compile's time and memory are those of the largest unit, not of the sum).
#pragma once

#include <boost/python.hpp>

#include "registry.hpp"

#include <Eigen/Core>

#include <sstream>
#include <stdexcept>
#include <string>

namespace dsc {
namespace py {

namespace bp = boost::python;
using VecMap = Eigen::Map<Eigen::VectorXd>;
using CVecMap = Eigen::Map<const Eigen::VectorXd>;

// A float64, C-contiguous numpy array held while bound.
struct Buffer {
  Py_buffer view{};
  bool held = false;
  double *data = nullptr;
  Py_ssize_t size = 0;

  void bind(const bp::object &obj, Py_ssize_t expected, const char *name, bool writable) {
    release();
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj.ptr(), &view, flags) != 0) {
      PyErr_Clear();
      throw std::invalid_argument(std::string(name) + ": expected a C-contiguous float64 array" +
                                  (writable ? " (writable)" : ""));
    }
    held = true;
    if (view.format == nullptr || std::string(view.format) != "d") {
      release();
      throw std::invalid_argument(std::string(name) + ": expected float64 data");
    }
    size = view.len / static_cast<Py_ssize_t>(sizeof(double));
    if (expected >= 0 && size != expected) {
      std::ostringstream msg;
      msg << name << ": expected " << expected << " numbers, got " << size;
      release();
      throw std::invalid_argument(msg.str());
    }
    data = static_cast<double *>(view.buf);
  }
  void release() {
    if (held) PyBuffer_Release(&view);
    held = false;
    data = nullptr;
    size = 0;
  }
  ~Buffer() { release(); }
};

// A copy of a float64 array of a known size.
inline Eigen::VectorXd copy_array(const bp::object &obj, Py_ssize_t n, const char *name) {
  Buffer b;
  b.bind(obj, n, name, false);
  return CVecMap(b.data, n);
}

inline bp::list to_list(const double *x, int n) {
  bp::list out;
  for (int i = 0; i < n; ++i) out.append(x[i]);
  return out;
}

}  // namespace py
}  // namespace dsc
