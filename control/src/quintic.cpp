#include "icart/control/quintic.hpp"

#include <stdexcept>

namespace icart::control {

QuinticMove::QuinticMove(const Vec3& start, const Vec3& goal, double duration, double t0)
    : start_(start), delta_(poseDiff(goal, start)), duration_(duration), t0_(t0) {
  if (!(duration > 0.0)) throw std::invalid_argument("quintic: duration must be positive");
}

QuinticMove::Sample QuinticMove::at(double t) const noexcept {
  double tau = (t - t0_) / duration_;
  tau = tau < 0.0 ? 0.0 : (tau > 1.0 ? 1.0 : tau);
  const double t2 = tau * tau, t3 = t2 * tau, t4 = t3 * tau, t5 = t4 * tau;
  const double s = 10.0 * t3 - 15.0 * t4 + 6.0 * t5;
  const double ds = (30.0 * t2 - 60.0 * t3 + 30.0 * t4) / duration_;
  const double dds = (60.0 * tau - 180.0 * t2 + 120.0 * t3) / (duration_ * duration_);
  Sample out{start_ + s * delta_, ds * delta_, dds * delta_};
  out.pos.z() = wrapAngle(out.pos.z());
  return out;
}

}  // namespace icart::control
