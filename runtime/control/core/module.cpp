// motorik's compiled tick core: the Python module `motorik.runtime.control._core`.
// What it computes and why is documented in runtime/control/compiled.py; each part's
// reference implementation is the pure-Python code named in its header.
#include <Eigen/Core>
#include <pybind11/pybind11.h>

#include "bindings.hpp"

namespace py = pybind11;

PYBIND11_MODULE(_core, m) {
  m.doc() = "motorik's compiled tick core (see runtime/control/compiled.py)";
  m.attr("EIGEN_VERSION") = py::str(std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) + "." +
                                    std::to_string(EIGEN_MINOR_VERSION));
  motorik::bind_gauss(m);
  motorik::bind_tick(m);
  motorik::bind_loop(m);
}
