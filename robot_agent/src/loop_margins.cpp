#include "icart/robot_agent/loop_margins.hpp"

namespace icart::robot_agent {

TransportAxes transport_axes(const AgentParams& agent, const CarriedCar& car, double r, const LoopAssumptions& a) {
  StepPlan plan;
  plan.kind = StepKind::kTransport;
  plan.car_length = car.length;
  plan.car_width = car.width;
  plan.car_mass_kg = car.mass_kg;
  AgentParams docked = agent;
  docked.base_in_car = Vec3(0.0, r, 0.0);
  plan.role = Role::kFollower;
  const AgentParams p = transport_params(plan, docked);
  const control::ControllerParams& c = p.controller;
  const control::Load load = carried_load(plan, docked);
  const double dt = c.dt;

  control::loop::PairAxis base;
  base.estimator_a = c.estimator.a;
  base.estimator_b = c.estimator.b;
  base.control_delay_s = 1.5 * dt;  // sensed at tick k, commanded over k..k+1, held
  base.link_delay_s = 0.5 / p.link_rate + a.link_latency_ticks * dt;
  base.caster_lag_s = a.caster_lag_s;
  base.count_deflection = c.count_deflection;
  base.improved = a.improved;
  base.improved_tau_s = c.improved_tau;

  TransportAxes out{base, base};
  control::loop::PairAxis& t = out.translation;
  t.mass = load.mass;
  t.impedance_m = c.impedance.M(0, 0);
  t.impedance_d = c.impedance.D(0, 0);
  t.impedance_k = c.impedance.K(0, 0);
  t.coupling_k = t.sensed_k = a.coupling_stiffness.x();
  t.coupling_c = t.sensed_c = a.coupling_damping.x();
  t.tracker_kp = p.tracker.kp.x();
  // Yaw about the car centre: each anchor is r to the car's side, so its
  // coupling's translation acts on the lever r (k r^2), and an impedance
  // diagonal at the anchor reads M_theta + r^2 M_x at the centre (its
  // x-theta cross terms, opposite for the two robots, are left out).
  control::loop::PairAxis& y = out.yaw;
  const double lever = c.anchor.squaredNorm();
  y.mass = load.inertia;
  y.impedance_m = c.impedance.M(2, 2) + lever * c.impedance.M(0, 0);
  y.impedance_d = c.impedance.D(2, 2) + lever * c.impedance.D(0, 0);
  y.impedance_k = c.impedance.K(2, 2) + lever * c.impedance.K(0, 0);
  y.coupling_k = a.coupling_stiffness.z() + a.coupling_stiffness.x() * r * r;
  y.coupling_c = a.coupling_damping.z() + a.coupling_damping.x() * r * r;
  y.sensed_k = a.coupling_stiffness.z();
  y.sensed_c = a.coupling_damping.z();
  y.tracker_kp = p.tracker.kp.z();
  return out;
}

}  // namespace icart::robot_agent
