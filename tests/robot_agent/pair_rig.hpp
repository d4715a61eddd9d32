#pragma once
// Test support (garage_executor_test, realtime_test): a transport's car
// trajectory on a curve, and a pair of GarageExecutors docked either side of
// a car in the simulated demo garage, linked over loopback UDP and stepped
// tick by tick in lockstep (deterministic).
#include "icart/robot_agent/config.hpp"
#include "icart/robot_agent/garage.hpp"
#include "icart/robot_agent/link.hpp"
#include "icart/sim/garage_world.hpp"
#include "icart/hw/net.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

namespace icart::robot_agent::test {

using control::Vec3;

inline std::string sourceDir() {
  const char* s = std::getenv("ICART_SOURCE_DIR");
  return s ? s : ".";
}

/// An agent's parameters as icart-agent sets them from the default config.
inline AgentParams agentParams(double dt) {
  AgentParams p = agent_params(default_agent_config());
  p.controller.dt = dt;
  return p;
}


/// The car's trajectory of a transport: from (20, 6) heading +x along an arc
/// of radius R to the left (the heading along the tangent, so the car turns
/// while it translates), accelerating at `a` to `v`, then cruising.
struct CarArc {
  double R = 3.0, v = 0.5, a = 0.25, duration = 12.0;
  double cx = 20.0, cy = 6.0 + 3.0;  // the arc's centre
  Vec3 at(double s) const {
    const double th = s / R;
    return {cx + R * std::sin(th), cy - R * std::cos(th), th};
  }
  double length(double t) const {
    const double ta = v / a;
    return t < ta ? 0.5 * a * t * t : 0.5 * a * ta * ta + v * (t - ta);
  }
  double speed(double t) const { return std::min(v, a * t); }
  std::vector<TrajPoint> samples() const {
    std::vector<TrajPoint> out;
    for (double t = 0; t <= duration + 1e-9; t += 0.1) {
      const Vec3 p = at(length(t));
      const double sp = speed(t);
      out.push_back({t, p.x(), p.y(), p.z(), sp * std::cos(p.z()), sp * std::sin(p.z()), sp / R});
    }
    return out;
  }
  double offPath(const Vec3& p) const { return std::abs(std::hypot(p.x() - cx, p.y() - cy) - R); }
  /// Heading error to the path's tangent at the nearest point.
  double headingOff(const Vec3& p) const {
    const double tangent = std::atan2(p.y() - cy, p.x() - cx) + M_PI / 2;
    return std::abs(std::remainder(p.z() - tangent, 2 * M_PI));
  }
};

/// Turns the casters of robots 0 .. n-1 to `steer`, wheels still, over 1 s
/// of world time (3 rad/s reaches any angle); no executor is stepped.
inline void turnCastersTo(icart::sim::GarageWorld& world, int n, const std::array<double, 2>& steer) {
  control::CasterState c;
  c.steer = steer;
  c.wheel_rate = {0.0, 0.0};
  for (int k = 0; k < 1000; ++k) {
    for (int i = 0; i < n; ++i) world.command(i, c, icart::hw::Lift::kKeep);
    world.step(1e-3);
  }
}

/// Two executors (robots 0 and 1 of the demo garage, docked either side of
/// a car) and their partner link over loopback UDP, stepped tick by tick.
struct PairRig {
  icart::sim::GarageWorldOptions wo;
  std::unique_ptr<icart::sim::GarageWorld> world;
  AgentParams params;
  std::array<std::unique_ptr<GarageExecutor>, 2> exec;
  std::array<PartnerLink, 2> link;
  std::array<Vec3, 2> dock{};
  std::uint64_t tick = 0;
  static constexpr double kDt = 1e-3;
  /// Called with true just before and false just after each robot's loop
  /// body (link receive + GarageExecutor::step), e.g. to arm a counter.
  void (*around_step)(bool) = nullptr;

  /// follower_drop: fault injection on the follower's datagrams (its heartbeats).
  /// follower_dock_error: robot 1 stands this far off its docked pose (car
  /// frame), as after a real dock; the lifter still takes the car at the
  /// nominal pose, so the lift preloads the couplings.
  /// A sedan's footprint; its mass is the constructor's (0: assumed from the size, 1,510 kg).
  static constexpr double kCarLength = 4.6, kCarWidth = 1.85;
  explicit PairRig(const Vec3& car, double follower_drop = 0.0, std::uint64_t seed = 1,
                   const Vec3& follower_dock_error = Vec3::Zero(), double car_mass_kg = 0.0)
      : link{PartnerLink{"127.0.0.1", 0}, PartnerLink{"127.0.0.1", 0, follower_drop, seed}} {
    wo.layout = icart::layout::load_layout(sourceDir() + "/garages/demo.json");
    wo.cars.push_back({"C1", car, kCarLength, kCarWidth, car_mass_kg});
    world = std::make_unique<icart::sim::GarageWorld>(wo);
    icart::layout::CarSpec spec = wo.layout.max_car;
    spec.length = kCarLength;
    spec.width = kCarWidth;
    const double off = icart::layout::dock_offset(wo.layout.robot, spec);
    params = agentParams(kDt);
    params.coupling_stiffness = wo.coupling.stiffness;  // as the hardware reports it
    for (int i = 0; i < 2; ++i) {
      dock[static_cast<std::size_t>(i)] = Vec3(0, i == 0 ? off : -off, 0);
      const Vec3 stand = dock[static_cast<std::size_t>(i)] + (i == 1 ? follower_dock_error : Vec3::Zero());
      world->setRobotPose(i, icart::control::compose(car, stand));
      exec[static_cast<std::size_t>(i)] = std::make_unique<GarageExecutor>(params, world->basePose(i));
    }
  }
  /// Robot 0 leads, robot 1 follows.
  void submit(int i, StepKind kind, std::vector<TrajPoint> traj, double start_s, const char* id) {
    GarageExecutor& e = *exec[static_cast<std::size_t>(i)];
    StepPlan* p = e.acquire();
    ASSERT_NE(p, nullptr);
    p->job_id = 1;
    p->step_id = {};
    std::snprintf(p->step_id.data(), p->step_id.size(), "%s", id);
    p->kind = kind;
    p->role = i == 0 ? Role::kLeader : Role::kFollower;
    p->traj = std::move(traj);
    p->start_s = start_s;
    // The car, as the server names it in a step: the gains follow its mass.
    p->car_length = kCarLength;
    p->car_width = kCarWidth;
    p->car_mass_kg = world->carMass(0);
    p->partner = icart::hw::net::make_peer("127.0.0.1", link[static_cast<std::size_t>(1 - i)].port());
    AgentParams ap = e.params();
    ap.base_in_car = dock[static_cast<std::size_t>(i)];
    e.prepare(*p, ap);
    e.submit(p);
  }
  std::array<CommandSample, 2> step(std::array<bool, 2> cancel = {false, false}) {
    std::array<CommandSample, 2> c;
    for (int i = 0; i < 2; ++i) {
      const auto u = static_cast<std::size_t>(i);
      TickInput in;
      in.sensor.tick = tick;
      in.sensor.t = static_cast<double>(tick) * kDt;
      in.sensor.encoders = world->encoders(i);
      in.sensor.wrench = world->sensorWrench(i);
      in.sensor.lifted = world->lifted(i);
      in.cancel = cancel[u];
      if (around_step) around_step(true);
      while (in.n_link < static_cast<int>(in.link.size()) && link[u].receive(in.link[static_cast<std::size_t>(in.n_link)]))
        ++in.n_link;
      c[u] = exec[u]->step(in, link[u]);
      if (around_step) around_step(false);
    }
    for (int i = 0; i < 2; ++i) world->command(i, c[static_cast<std::size_t>(i)].casters, c[static_cast<std::size_t>(i)].lift);
    world->step(kDt);
    ++tick;
    return c;
  }
  double t() const { return static_cast<double>(tick) * kDt; }
};


}  // namespace icart::robot_agent::test
