#pragma once
// A timed planar trajectory as a plain value: what the planner produces, the server
// stores and dispatches, and the simulator and robot agents follow.
#include <string>
#include <string_view>
#include <vector>

#include "icart/layout/geometry.hpp"

namespace icart::layout {

/// One sample: time (s, on the caller's clock), pose, velocity and acceleration in the
/// world frame. theta is unwrapped (continuous across +-pi).
struct TrajectorySample {
  double t = 0.0;
  double x = 0.0, y = 0.0, theta = 0.0;
  double vx = 0.0, vy = 0.0, omega = 0.0;
  double ax = 0.0, ay = 0.0, alpha = 0.0;
};

/// Pose, velocity and acceleration at one instant.
struct TrajectoryState {
  Pose2 pose;
  double vx = 0.0, vy = 0.0, omega = 0.0;
  double ax = 0.0, ay = 0.0, alpha = 0.0;
};

/// Samples at a fixed step `dt` from samples.front().t to samples.back().t. Both ends are at
/// rest (zero velocity and acceleration).
struct Trajectory {
  double dt = 0.1;
  std::vector<TrajectorySample> samples;

  bool empty() const { return samples.empty(); }
  double start_time() const { return samples.empty() ? 0.0 : samples.front().t; }
  double end_time() const { return samples.empty() ? 0.0 : samples.back().t; }
  double duration() const { return end_time() - start_time(); }
  /// Path length of the centre (m), summed over samples.
  double length() const;
};

/// A rest-to-rest trapezoidal profile over `distance` at speed `v` and
/// acceleration `a` (a triangle when too short to reach v): the distance
/// travelled and the speed at time t, held at the end after T.
struct Trapezoid {
  double distance = 0, a = 1, ta = 0, v_peak = 0, tc = 0, T = 0;
  Trapezoid(double distance_m, double v, double acc);
  void at(double t, double& s, double& speed) const;
};

/// State at time t: cubic Hermite interpolation of pose from the neighbouring samples'
/// poses and velocities, linear in acceleration; before the start / after the end the
/// trajectory holds its first / last pose at rest. Real-time safe (no allocation).
TrajectoryState sample(const Trajectory& trajectory, double t);

/// The same trajectory `delay` seconds later.
Trajectory shifted(const Trajectory& trajectory, double delay);

/// JSON text {"dt":..,"samples":[[t,x,y,theta,vx,vy,omega,ax,ay,alpha],...]}.
std::string to_json(const Trajectory& trajectory);

/// Parses to_json's output; throws std::invalid_argument with a message on malformed input
/// (wrong shape, non-finite numbers, times not increasing by dt).
Trajectory trajectory_from_json(std::string_view text);

}  // namespace icart::layout
