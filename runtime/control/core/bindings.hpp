// Each part of the core registers its Python names in its own bind_*.cpp.
#pragma once

#include <pybind11/pybind11.h>

namespace motorik {
void bind_gauss(pybind11::module_& m);  // bind_gauss.cpp: GaussSolver (tests compare it with gauss.py)
void bind_tick(pybind11::module_& m);   // bind_tick.cpp: ModelCore, SkillCore
void bind_loop(pybind11::module_& m);   // bind_loop.cpp: the loop's state watch and torque clamp
}  // namespace motorik
