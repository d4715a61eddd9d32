#pragma once
/// @file Quintic time scaling: s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, which
/// has zero velocity and acceleration at both ends (the paper's experiment
/// trajectory: 1 m along y in 20 s).
#include "icart/control/types.hpp"

namespace icart::control {

/// A straight planar move from start to goal in `duration` seconds,
/// starting at t0. Real-time safe.
class QuinticMove {
 public:
  struct Sample {
    Vec3 pos;
    Vec3 vel;
    Vec3 acc;
  };
  /// Throws std::invalid_argument if duration <= 0.
  QuinticMove(const Vec3& start, const Vec3& goal, double duration, double t0 = 0.0);

  /// Pose, velocity and acceleration at time t (held at the ends outside the move).
  Sample at(double t) const noexcept;

  double duration() const noexcept { return duration_; }
  double t0() const noexcept { return t0_; }

 private:
  Vec3 start_, delta_;
  double duration_, t0_;
};

}  // namespace icart::control
