// Robust rotation part of a 3x3 deformation gradient: the runtime's (model/polar.hpp), so
// the reference and the nonlinear tier rotate their elements the same way.
#pragma once
#include "model/polar.hpp"

namespace hm::reference {
using fem::polar_rotation;
}  // namespace hm::reference
