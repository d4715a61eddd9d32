#include "icart/control/load.hpp"

#include <cmath>
#include <stdexcept>

namespace icart::control {

ControllerParams scale_for_load(const ControllerParams& tuned, const Load& tuned_for, const Load& load) {
  if (!(tuned_for.mass > 0 && tuned_for.inertia > 0 && load.mass > 0 && load.inertia > 0))
    throw std::invalid_argument("scale_for_load: masses and inertias must be positive");
  const double rm = std::sqrt(load.mass / tuned_for.mass);
  const double ri = std::sqrt(load.inertia / tuned_for.inertia);
  const Mat3 s = Vec3(rm, rm, ri).asDiagonal();
  ControllerParams p = tuned;
  p.impedance.M = s * tuned.impedance.M * s;
  p.impedance.D = s * tuned.impedance.D * s;
  p.impedance.K = s * tuned.impedance.K * s;
  return p;
}

}  // namespace icart::control
