// Python names of the compiled Gauss solver (placeholder until the port lands).
#include "bindings.hpp"

namespace motorik {
void bind_gauss(pybind11::module_&) {}
}  // namespace motorik
