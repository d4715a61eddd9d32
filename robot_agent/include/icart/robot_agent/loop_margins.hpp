#pragma once
/// @file The pair's linearised loop (control/pair_loop.hpp) on one
/// transport, with the controller that transport runs (transport_params):
/// what icart-margins prints and what the margin tests hold the agent's
/// gains to (docs/control.md, "The linearised loop and its margins").
#include "icart/control/pair_loop.hpp"
#include "icart/robot_agent/garage.hpp"

namespace icart::robot_agent {

/// What the linear model takes that the agent's parameters do not hold.
struct LoopAssumptions {
  /// The casters' steering-rate limit as a first-order lag of the base's
  /// velocity [s]: a steering correction of about 0.15 rad takes 50 ms at
  /// the robots' 3 rad/s (docs/control.md).
  double caster_lag_s = 0.05;
  int link_latency_ticks = 1;  ///< the link's latency [control periods]
  /// The coupling (x, y, theta) as the hardware has it: stiffness and damping.
  Vec3 coupling_stiffness{2e4, 2e4, 5e4};
  Vec3 coupling_damping{725.0, 725.0, 2120.0};
  bool improved = false;  ///< the leader runs Compensation::kImproved
};

struct TransportAxes {
  control::loop::PairAxis translation, yaw;
};

/// The car a transport carries, as its step names it [m, kg].
struct CarriedCar {
  double length = 0.0, width = 0.0, mass_kg = 0.0;
};

/// Both axes of a transport of `car` by robots docked `dock_offset` [m] to
/// its sides.
TransportAxes transport_axes(const AgentParams& agent, const CarriedCar& car, double dock_offset,
                             const LoopAssumptions& a);

}  // namespace icart::robot_agent
