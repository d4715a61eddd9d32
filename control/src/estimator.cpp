#include "icart/control/estimator.hpp"

#include <stdexcept>

namespace icart::control {

EstimatorIntegrator::EstimatorIntegrator(const EstimatorGains& gains, double dt)
    : gains_(gains), dt_(dt), k1_(gains.a * dt + 0.5 * gains.b * dt * dt), k2_(gains.b * dt) {
  if (!(gains.a > 0.0)) throw std::invalid_argument("estimator: a must be positive");
  if (!(gains.b > 0.0)) throw std::invalid_argument("estimator: b must be positive");
  if (!(dt > 0.0)) throw std::invalid_argument("estimator: dt must be positive");
}

}  // namespace icart::control
