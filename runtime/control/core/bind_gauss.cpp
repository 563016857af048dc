// Python names of the compiled Gauss solver (placeholder until the port lands).
#include "bindings.hpp"

namespace motorik {
void bind_gauss(pybind11::module_& m) { m.attr("BOUNDED_SOLVER") = false; }  // the stub solver has no bounds
}  // namespace motorik
