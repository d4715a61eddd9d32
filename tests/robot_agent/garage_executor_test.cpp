// The garage executor driving a simulated robot of the garage in lockstep,
// in process (GarageWorld stepped tick by tick by the test: deterministic):
// a cancelled path step slows the robot down along its path at the stop
// deceleration, then fails with the cause; a step with a start instant waits
// for it.
#include "icart/layout/trajectory.hpp"
#include "icart/robot_agent/garage.hpp"
#include "icart/robot_agent/link.hpp"
#include "icart/sim/garage_world.hpp"
#include "pair_rig.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

using namespace icart::robot_agent;
using icart::control::Vec3;

namespace {

std::string source() {
  const char* s = std::getenv("ICART_SOURCE_DIR");
  return s ? s : ".";
}

/// A 1 m/s-class robot path: from (5, 9) heading +x, along an arc of radius
/// R to the left (heading along the tangent), accelerating at `a` to `v`,
/// then cruising; samples every 0.1 s like the planner's.
struct ArcPath {
  double R = 6.0, v = 0.8, a = 0.4, duration = 14.0, wait = 0.0;
  Vec3 at(double s) const {  // pose after arc length s
    const double th = s / R;
    return {5.0 + R * std::sin(th), 9.0 + R * (1.0 - std::cos(th)), th};
  }
  double length(double t) const {  // arc length after t
    t -= wait;
    if (t <= 0) return 0;
    const double ta = v / a;
    return t < ta ? 0.5 * a * t * t : 0.5 * a * ta * ta + v * (t - ta);
  }
  double speed(double t) const {
    t -= wait;
    return t <= 0 ? 0.0 : std::min(v, a * t);
  }
  std::vector<TrajPoint> samples() const {
    std::vector<TrajPoint> out;
    for (double t = wait; t <= duration + 1e-9; t += 0.1) {
      const Vec3 p = at(length(t));
      const double sp = speed(t);
      out.push_back({t, p.x(), p.y(), p.z(), sp * std::cos(p.z()), sp * std::sin(p.z()), sp / R});
    }
    return out;
  }
  /// Distance from a point to the arc (the path's geometry).
  double offPath(const Vec3& p) const {
    const double cx = 5.0, cy = 9.0 + R;
    return std::abs(std::hypot(p.x() - cx, p.y() - cy) - R);
  }
};

struct Rig {
  icart::sim::GarageWorldOptions wo;
  std::unique_ptr<icart::sim::GarageWorld> world;
  AgentParams params;
  std::unique_ptr<GarageExecutor> exec;
  PartnerLink link{"127.0.0.1", 0};
  std::uint64_t tick = 0;
  static constexpr double kDt = 1e-3;

  Rig() {
    wo.layout = icart::layout::load_layout(source() + "/garages/demo.json");
    world = std::make_unique<icart::sim::GarageWorld>(wo);
    world->setRobotPose(0, Vec3(5.0, 9.0, 0.0));
    world->setRobotPose(1, Vec3(30.0, 9.0, 0.0));  // out of the way
    params = icart::robot_agent::test::agentParams(kDt);
    params.coupling_stiffness = wo.coupling.stiffness;  // as the hardware reports it
    // The garage's robots start with their casters across (90 degrees); the
    // paths here start along +x. These tests are about a step's time base,
    // so the casters point along the path first (else the executor turns
    // them before it moves, kAlignStart, and the path starts later).
    icart::robot_agent::test::turnCastersTo(*world, 1, {0.0, 0.0});
    exec = std::make_unique<GarageExecutor>(params, world->basePose(0));
  }
  void submit(StepKind kind, std::vector<TrajPoint> traj, double start_s = -1) {
    StepPlan* p = exec->acquire();
    ASSERT_NE(p, nullptr);
    p->job_id = 1;
    p->step_id = {};
    std::snprintf(p->step_id.data(), p->step_id.size(), "1:step");
    p->kind = kind;
    p->role = Role::kLeader;
    p->traj = std::move(traj);
    p->start_s = start_s;
    exec->prepare(*p, params);
    exec->submit(p);
  }
  CommandSample step(bool cancel = false) {
    TickInput in;
    in.sensor.tick = tick;
    in.sensor.t = static_cast<double>(tick) * kDt;
    in.sensor.encoders = world->encoders(0);
    in.sensor.wrench = world->sensorWrench(0);
    in.sensor.lifted = world->lifted(0);
    in.cancel = cancel;
    const CommandSample c = exec->step(in, link);
    world->command(0, c.casters, c.lift);
    world->command(1, world->encoders(1), icart::hw::Lift::kKeep);
    world->step(kDt);
    ++tick;
    return c;
  }
  double t() const { return static_cast<double>(tick) * kDt; }
};

}  // namespace

TEST(GarageExecutor, CancelledPathStepSlowsDownAlongItsPathAtTheStopDeceleration) {
  Rig rig;
  const ArcPath path;
  rig.submit(StepKind::kApproach, path.samples());
  const double cancel_at = 5.0;  // cruising at 0.8 m/s since t = 2 s
  // Speed of the true base, over 20 ms windows; acceleration over 20 ms of those.
  std::vector<Vec3> poses;
  std::vector<double> speed;
  double max_off = 0.0, peak_decel = 0.0, speed_at_cancel = 0.0;
  bool cancelled = false;
  long stopping_ticks = 0;
  std::optional<StepEvent> end;
  double end_t = 0.0;
  while (rig.t() < 30.0 && !end) {
    const bool cancel = rig.t() >= cancel_at && !cancelled;
    if (cancel) cancelled = true;
    const CommandSample c = rig.step(cancel);
    if (c.state == icart::robot_agent::AgentState::kStopping) ++stopping_ticks;
    poses.push_back(rig.world->basePose(0));
    const std::size_t n = poses.size();
    if (n > 20) speed.push_back((poses[n - 1] - poses[n - 21]).head<2>().norm() / 0.02);
    const std::size_t m = speed.size();
    if (cancelled && m > 20) {
      peak_decel = std::max(peak_decel, (speed[m - 21] - speed[m - 1]) / 0.02);
    } else if (m > 0) {
      speed_at_cancel = speed[m - 1];
    }
    max_off = std::max(max_off, path.offPath(rig.world->basePose(0)));
    StepEvent e;
    while (rig.exec->popEvent(e))
      if (e.kind != StepEvent::kProgress) {
        end = e;
        end_t = rig.t();
      }
  }
  ASSERT_TRUE(end.has_value());
  EXPECT_EQ(end->kind, StepEvent::kFailed);
  EXPECT_EQ(end->cause, StopCause::kCancel);
  EXPECT_NEAR(speed_at_cancel, 0.8, 0.05);
  // It slowed down over about v / a (1.6 s) plus the jerk ramp, not at once.
  const double v = 0.8, a = rig.params.safety.decel;
  EXPECT_GT(end_t - cancel_at, v / a);
  EXPECT_LT(end_t - cancel_at, v / a + 1.0);
  EXPECT_GT(stopping_ticks, 1500);
  // The deceleration stays at the limit (the tracker adds a little).
  EXPECT_LT(peak_decel, 1.1 * a) << "peak deceleration " << peak_decel;
  EXPECT_GT(peak_decel, 0.8 * a);
  // On its path all along, and still at the end, about v^2 / 2a past the cancel.
  EXPECT_LT(max_off, 0.02) << "left its path by " << max_off << " m";
  const Vec3 cancel_pose = path.at(path.length(cancel_at));
  const Vec3 stop_pose = rig.world->basePose(0);
  const double travelled = (stop_pose - cancel_pose).head<2>().norm();
  EXPECT_GT(travelled, v * v / (2 * a));
  EXPECT_LT(travelled, v * v / (2 * a) + v * GarageExecutor::kStopJerkTime + 0.1);
  for (int k = 0; k < 1000; ++k) rig.step();
  EXPECT_LT((rig.world->basePose(0) - stop_pose).head<2>().norm(), 0.005) << "it did not stay still";
  std::cout << "cancel at 0.8 m/s: stopped after " << end_t - cancel_at << " s and " << travelled
            << " m, peak deceleration " << peak_decel << " m/s^2, at most " << max_off * 1000
            << " mm off the path\n";
}

TEST(GarageExecutor, AStepWithAStartInstantWaitsForIt) {
  Rig rig;
  ArcPath path;
  path.duration = 4.0;
  rig.submit(StepKind::kApproach, path.samples(), 2.0);
  const Vec3 p0 = rig.world->basePose(0);
  while (rig.t() < 1.99) rig.step();
  EXPECT_LT((rig.world->basePose(0) - p0).head<2>().norm(), 1e-4) << "moved before its start";
  std::optional<StepEvent> end;
  while (rig.t() < 30.0 && !end) {
    rig.step();
    StepEvent e;
    while (rig.exec->popEvent(e))
      if (e.kind != StepEvent::kProgress) end = e;
  }
  ASSERT_TRUE(end.has_value());
  EXPECT_EQ(end->kind, StepEvent::kCompleted);
  EXPECT_GT(end->t, 2.0 + 4.0);  // the path ran from t = 2 s on the robot's clock
  EXPECT_LT(end->t, 2.0 + 4.0 + 1.0);
}

TEST(GarageExecutor, AStepReceivedJustAfterItsStartRunsFromItsStartAllTheSame) {
  Rig rig;
  ArcPath path;
  path.duration = 4.0;
  while (rig.t() < 1.2) rig.step();
  rig.submit(StepKind::kApproach, path.samples(), 1.0);  // 0.2 s late (a slow message)
  std::optional<StepEvent> end;
  double max_off = 0.0;
  while (rig.t() < 30.0 && !end) {
    rig.step();
    max_off = std::max(max_off, path.offPath(rig.world->basePose(0)));
    StepEvent e;
    while (rig.exec->popEvent(e))
      if (e.kind != StepEvent::kProgress) end = e;
  }
  ASSERT_TRUE(end.has_value());
  EXPECT_EQ(end->kind, StepEvent::kCompleted);
  EXPECT_LT(end->t, 1.0 + 4.0 + 0.1) << end->t;  // on the time base of its start (1.0 s), not of its arrival (1.2 s)
  EXPECT_LT(max_off, 0.02);
}

TEST(GarageExecutor, ACancelWhileWaitingAtTheStartOfThePathStopsAtOnce) {
  Rig rig;
  ArcPath path;
  path.wait = 3.0;  // a planned wait at the head of the trajectory
  path.duration = 6.0;
  rig.submit(StepKind::kApproach, path.samples());
  const Vec3 p0 = rig.world->basePose(0);
  while (rig.t() < 1.0) rig.step();
  rig.step(true);
  std::optional<StepEvent> end;
  for (int k = 0; k < 100 && !end; ++k) {
    rig.step();
    StepEvent e;
    while (rig.exec->popEvent(e))
      if (e.kind != StepEvent::kProgress) end = e;
  }
  ASSERT_TRUE(end.has_value());
  EXPECT_EQ(end->kind, StepEvent::kFailed);
  EXPECT_EQ(end->cause, StopCause::kCancel);
  for (int k = 0; k < 4000; ++k) rig.step();  // past where the path would have started
  EXPECT_LT((rig.world->basePose(0) - p0).head<2>().norm(), 1e-3);
}

using icart::robot_agent::test::CarArc;
using icart::robot_agent::test::PairRig;

// A cancel in the middle of a transport on a curved path: the leader's
// reference (the car's trajectory) slows down along the path at the stop
// deceleration with bounded jerk, the follower (told only by the link)
// keeps following forces, and the car comes to rest on its path, lifted
// and still. Before, the leader froze its controller and decelerated in a
// straight line along its last rate, so a turning car left its path.
TEST(GarageExecutor, ACancelledTransportSlowsTheCarDownAlongItsCurvedPath) {
  const CarArc path;
  PairRig rig(path.at(0));
  rig.submit(0, StepKind::kLift, {}, -1, "1:lift");
  rig.submit(1, StepKind::kLift, {}, -1, "1:lift");
  std::array<std::optional<StepEvent>, 2> end;
  auto events = [&] {
    for (std::size_t i = 0; i < 2; ++i) {
      StepEvent e;
      while (rig.exec[i]->popEvent(e))
        if (e.kind != StepEvent::kProgress) end[i] = e;
    }
  };
  while (rig.t() < 3.0) {
    rig.step();
    events();
  }
  ASSERT_TRUE(end[0] && end[1]);
  ASSERT_EQ(end[0]->kind, StepEvent::kCompleted);
  ASSERT_EQ(end[1]->kind, StepEvent::kCompleted);
  ASSERT_TRUE(rig.world->carCarried(0));
  end = {};
  const double start = 3.5, cancel_at = start + 6.0;  // cruising at 0.5 m/s since 2 s into the move
  rig.submit(0, StepKind::kTransport, path.samples(), start, "1:transport");
  rig.submit(1, StepKind::kTransport, {}, start, "1:transport");
  std::vector<Vec3> poses;
  std::vector<double> speed;
  double peak_decel = 0.0, speed_at_cancel = 0.0, max_off_running = 0.0, max_off = 0.0, max_heading_off = 0.0;
  bool cancelled = false;
  Vec3 cancel_pose = Vec3::Zero();
  long stopping_ticks = 0;
  while (rig.t() < 40.0 && !(end[0] && end[1])) {
    const bool cancel = rig.t() >= cancel_at && !cancelled;
    if (cancel) {
      cancelled = true;
      cancel_pose = rig.world->carPose(0);
    }
    const auto c = rig.step({cancel, false});  // only the leader is told; the follower hears it on the link
    if (c[0].state == icart::robot_agent::AgentState::kStopping) ++stopping_ticks;
    const Vec3 car = rig.world->carPose(0);
    poses.push_back(car);
    const std::size_t n = poses.size();
    if (n > 20) speed.push_back((poses[n - 1] - poses[n - 21]).head<2>().norm() / 0.02);
    const std::size_t m = speed.size();
    if (cancelled && m > 20) peak_decel = std::max(peak_decel, (speed[m - 21] - speed[m - 1]) / 0.02);
    else if (m > 0) speed_at_cancel = speed[m - 1];
    if (rig.t() > start + 1.0) {
      (cancelled ? max_off : max_off_running) = std::max(cancelled ? max_off : max_off_running, path.offPath(car));
      if (cancelled) max_heading_off = std::max(max_heading_off, path.headingOff(car));
    }
    events();
  }
  ASSERT_TRUE(end[0] && end[1]) << "the pair did not end its transport";
  EXPECT_EQ(end[0]->kind, StepEvent::kFailed);
  EXPECT_EQ(end[0]->cause, StopCause::kCancel);
  EXPECT_EQ(end[1]->kind, StepEvent::kFailed);
  EXPECT_EQ(end[1]->cause, StopCause::kPeerStopped);
  EXPECT_NEAR(speed_at_cancel, path.v, 0.05);
  EXPECT_GT(stopping_ticks, 1000);  // it slowed down over about v / a, not at once
  // Bounded deceleration: the stop's 0.5 m/s^2; the car's compliance adds to
  // it (0.53 m/s^2 at the estimator gains a = b = 1.5, 0.89 at a = b = 2:
  // the slower estimate leaves more of the car's swing on its coupling).
  const double a = rig.params.safety.decel;
  EXPECT_LT(peak_decel, 2.0 * a) << "peak deceleration " << peak_decel;
  // The car stays on its path while it stops, and ends on it.
  const Vec3 stop_pose = rig.world->carPose(0);
  // (While it runs, the car lags its reference on the curve by the
  // compliance, a few centimetres off the arc; the stop must not add to it.)
  EXPECT_LT(max_off, max_off_running + 0.005) << "the car left its path by " << max_off << " m while stopping";
  EXPECT_LT(path.offPath(stop_pose), 0.01) << "at rest " << path.offPath(stop_pose) << " m off the path";
  EXPECT_LT(path.headingOff(stop_pose), 1.0 * M_PI / 180) << path.headingOff(stop_pose) * 180 / M_PI << " deg off the tangent";
  const double travelled = (stop_pose - cancel_pose).head<2>().norm();
  EXPECT_GT(travelled, 0.5 * path.v * path.v / (2 * a));
  EXPECT_LT(travelled, path.v * path.v / (2 * a) + path.v * GarageExecutor::kStopJerkTime + 0.15);
  // Both hold the car lifted and still.
  for (int k = 0; k < 2000; ++k) rig.step();
  EXPECT_TRUE(rig.world->carCarried(0));
  EXPECT_TRUE(rig.world->lifted(0) && rig.world->lifted(1));
  EXPECT_LT((rig.world->carPose(0) - stop_pose).head<2>().norm(), 0.002) << "the car did not stay still";
  EXPECT_EQ(rig.exec[0]->state(), icart::robot_agent::AgentState::kHolding);
  EXPECT_EQ(rig.exec[1]->state(), icart::robot_agent::AgentState::kHolding);
  // Nothing touched during or after the stop. (Contacts of the car with its
  // own robots in the first seconds of the transport are the known
  // transport-start instability, README "Known problems", not the stop's.)
  for (const auto& c : rig.world->contacts())
    if (c.t >= cancel_at) ADD_FAILURE() << "contact at t=" << c.t << ": " << c.a << " / " << c.b;
    else std::cout << "(contact before the cancel, at t=" << c.t << ": " << c.a << " / " << c.b << ")\n";
  std::cout << "transport cancelled at " << speed_at_cancel << " m/s on a " << path.R << " m arc: " << travelled
            << " m to rest, peak deceleration " << peak_decel << " m/s^2, off the path at most " << max_off * 1000
            << " mm (running: " << max_off_running * 1000 << " mm), heading at most " << max_heading_off * 180 / M_PI
            << " deg off the tangent, at rest " << path.offPath(stop_pose) * 1000 << " mm and "
            << path.headingOff(stop_pose) * 180 / M_PI << " deg off\n";
}

// 25 % of the follower's heartbeats to the leader lost (the DISABLED e2e
// repro, tests/e2e/faults_test.cpp): the leader's 200 ms timeout needs 10
// losses in a row, so the transport itself is never stopped; what stopped it
// was its very end. The leader completes 200 ticks after it raised its done
// flag, and the follower completes (and falls silent) as soon as it hears
// the flag, so when the follower's last heartbeat before that was lost the
// leader's silence count passed 200 ticks just before it would have
// completed: "link lost" at the last tick (4 of these 12 seeds before the
// fix). Now the leader does not count the silence once it has said it is
// done. Every seed here must complete.
TEST(GarageExecutor, QuarterOfTheFollowersHeartbeatsLostTheTransportStillCompletes) {
  CarArc path;
  path.duration = 6.0;
  int completed = 0, link_lost = 0;
  for (std::uint64_t seed = 1; seed <= 12; ++seed) {
    PairRig rig(path.at(0), 0.25, seed);
    rig.submit(0, StepKind::kLift, {}, -1, "1:lift");
    rig.submit(1, StepKind::kLift, {}, -1, "1:lift");
    // A start off the link's 20-tick grid, as the server's are.
    const double start = 3.0 + 0.0005 + 0.0017 * static_cast<double>(seed);
    rig.submit(0, StepKind::kTransport, path.samples(), start, "1:transport");
    rig.submit(1, StepKind::kTransport, {}, start, "1:transport");
    std::array<std::optional<StepEvent>, 2> end;
    int transports_ended = 0;
    while (rig.t() < 20.0 && transports_ended < 2) {
      rig.step();
      for (std::size_t i = 0; i < 2; ++i) {
        StepEvent e;
        while (rig.exec[i]->popEvent(e))
          if (e.kind != StepEvent::kProgress && std::string(e.step_id.data()) == "1:transport") {
            end[i] = e;
            ++transports_ended;
          }
      }
    }
    ASSERT_TRUE(end[0] && end[1]) << "seed " << seed;
    const bool ok = end[0]->kind == StepEvent::kCompleted && end[1]->kind == StepEvent::kCompleted;
    completed += ok ? 1 : 0;
    link_lost += end[0]->cause == StopCause::kLinkLost ? 1 : 0;
    EXPECT_TRUE(ok) << "seed " << seed << ": leader " << end[0]->reason.data() << ", follower " << end[1]->reason.data()
                    << " (" << rig.link[1].dropped() << " of " << rig.link[1].dropped() + rig.link[1].sent()
                    << " heartbeats dropped)";
  }
  std::cout << "25 % heartbeat loss: " << completed << " of 12 transports completed, " << link_lost
            << " stopped by 'link lost'\n";
}

// The server sends a transport's two steps over two connections, and under
// load one may reach its robot well after the start instant. Submitted
// 1.5 s after the leader's start (past kLateStartCatchUp, so the follower
// starts on its own clock), the follower's step used to leave the leader
// alone with the car for longer than the link timeout: link lost. The
// leader's reference now waits for the follower's first datagram.
TEST(GarageExecutor, AFollowerWhoseTransportArrivesLateIsWaitedForAndTheTransportCompletes) {
  CarArc path;
  path.duration = 6.0;
  struct Run {
    std::array<std::optional<StepEvent>, 2> end;
    Vec3 car_when_follower_starts = Vec3::Zero(), car_at_end = Vec3::Zero();
  };
  auto run = [&](double late) {
    Run r;
    PairRig rig(path.at(0));
    rig.submit(0, StepKind::kLift, {}, -1, "1:lift");
    rig.submit(1, StepKind::kLift, {}, -1, "1:lift");
    const double start = 3.0;
    bool leader_sent = false, follower_sent = false;
    while (rig.t() < 25.0 && !(r.end[0] && r.end[1])) {
      if (!leader_sent && rig.t() >= 2.9) {
        leader_sent = true;
        rig.submit(0, StepKind::kTransport, path.samples(), start, "1:transport");
      }
      if (!follower_sent && rig.t() >= start + late) {
        follower_sent = true;
        r.car_when_follower_starts = rig.world->carPose(0);
        rig.submit(1, StepKind::kTransport, {}, start, "1:transport");
      }
      rig.step();
      for (std::size_t i = 0; i < 2; ++i) {
        StepEvent e;
        while (rig.exec[i]->popEvent(e))
          if (e.kind != StepEvent::kProgress && std::string(e.step_id.data()) == "1:transport") r.end[i] = e;
      }
    }
    r.car_at_end = rig.world->carPose(0);
    return r;
  };
  const Run on_time = run(0.0), late = run(1.5);
  for (const Run* r : {&on_time, &late}) {
    ASSERT_TRUE(r->end[0] && r->end[1]);
    EXPECT_EQ(r->end[0]->kind, StepEvent::kCompleted) << r->end[0]->reason.data();
    EXPECT_EQ(r->end[1]->kind, StepEvent::kCompleted) << r->end[1]->reason.data();
  }
  // The car did not move before its follower was there,
  EXPECT_LT((late.car_when_follower_starts - path.at(0)).head<2>().norm(), 0.005);
  // it went the same way, about 1.5 s later than planned.
  EXPECT_LT((late.car_at_end - on_time.car_at_end).head<2>().norm(), 0.01);
  EXPECT_NEAR(late.end[0]->t - on_time.end[0]->t, 1.5, 0.1);
}

namespace {
using icart::layout::Trapezoid;

/// A straight move of `dist` from `p0` along the world direction `dir`
/// (heading kept), trapezoidal at `v`, `a`; samples every 0.1 s.
std::vector<TrajPoint> straight(const Vec3& p0, double dir, double dist, double v, double a) {
  const Trapezoid pr(dist, v, a);
  std::vector<TrajPoint> out;
  for (double t = 0;; t += 0.1) {
    double s, sp;
    pr.at(t, s, sp);
    out.push_back({t, p0.x() + s * std::cos(dir), p0.y() + s * std::sin(dir), p0.z(), sp * std::cos(dir),
                   sp * std::sin(dir), 0.0});
    if (t >= pr.T) break;
  }
  return out;
}

/// The garage's docking in process: both robots of a PairRig start 0.3 m
/// out from their docked poses, with their casters at `steer` (as the last
/// step left them, wheels still), and drive sideways in.
struct DockedPair {
  const Vec3 car;
  PairRig rig{car};
  std::array<Vec3, 2> docked{};
  std::array<std::optional<StepEvent>, 2> end;
  explicit DockedPair(std::array<double, 2> steer, const Vec3& car_pose = Vec3(20.0, 6.0, M_PI / 2)) : car(car_pose) {
    for (int i = 0; i < 2; ++i) {
      const auto u = static_cast<std::size_t>(i);
      docked[u] = rig.world->basePose(i);
      const double out = car.z() + (i == 0 ? M_PI / 2 : -M_PI / 2);
      rig.world->setRobotPose(i, docked[u] + Vec3(0.3 * std::cos(out), 0.3 * std::sin(out), 0));
    }
    icart::robot_agent::test::turnCastersTo(*rig.world, 2, steer);
    rig.tick += 1000;
    for (int i = 0; i < 2; ++i)
      rig.exec[static_cast<std::size_t>(i)] = std::make_unique<GarageExecutor>(rig.params, rig.world->basePose(i));
  }
  void events() {
    for (std::size_t i = 0; i < 2; ++i) {
      StepEvent e;
      while (rig.exec[i]->popEvent(e))
        if (e.kind != StepEvent::kProgress) end[i] = e;
    }
  }
  bool runUntilBothEnd(double limit) {
    while (rig.t() < limit && !(end[0] && end[1])) {
      rig.step();
      events();
    }
    return end[0] && end[1];
  }
  void dock() {
    end = {};
    for (int i = 0; i < 2; ++i) {
      const Vec3 pre = rig.world->basePose(i);
      const double in = car.z() + (i == 0 ? -M_PI / 2 : M_PI / 2);
      GarageExecutor& e = *rig.exec[static_cast<std::size_t>(i)];
      StepPlan* p = e.acquire();
      ASSERT_NE(p, nullptr);
      p->job_id = 1;
      std::snprintf(p->step_id.data(), p->step_id.size(), "1:dock");
      p->kind = StepKind::kDock;
      p->role = i == 0 ? Role::kLeader : Role::kFollower;
      p->traj = straight(pre, in, 0.3, 0.3, 0.5);
      e.prepare(*p, e.params());
      e.submit(p);
    }
    ASSERT_TRUE(runUntilBothEnd(rig.t() + 10.0));
    EXPECT_EQ(end[0]->kind, StepEvent::kCompleted);
    EXPECT_EQ(end[1]->kind, StepEvent::kCompleted);
  }
};
}  // namespace

// Casters left 180 degrees apart (one wheel reversed) by the step before: a
// robot that drove sideways at once had them turn opposite ways, the wheels
// pushing its two ends apart while they turned, and it swerved into the car
// it was docking to (robot R1 / car C1 at t = 4.15 s before the executor
// turned its casters first). Now both turn to one direction, wheels still,
// then it docks: no contact, both casters of each robot alike.
TEST(GarageExecutor, ADockFromCastersLeftHalfATurnApartTurnsThemFirstAndDoesNotTouchTheCar) {
  DockedPair pair({20.0 * M_PI / 180, -150.0 * M_PI / 180});
  pair.dock();
  for (int i = 0; i < 2; ++i) {
    const auto& e = pair.rig.world->encoders(i).steer;
    EXPECT_LT(std::abs(std::remainder(e[0] - e[1], 2 * M_PI)), 3.0 * M_PI / 180) << "robot " << i << "'s casters apart";
    EXPECT_LT((pair.rig.world->basePose(i) - pair.docked[static_cast<std::size_t>(i)]).head<2>().norm(), 0.01);
  }
  for (const auto& c : pair.rig.world->contacts()) ADD_FAILURE() << "contact at t=" << c.t << ": " << c.a << " / " << c.b;
}

// Every transport of the garage starts like this: the robots docked
// sideways, casters across their long axis, and the car driven along it (out
// of its bay or its slot), so each robot pulls from 1.475 m to the car's
// side. 6 m at 0.6 m/s from each of 12 caster states the step before may
// have left (wheels forward, reversed, one of each): every dock and
// transport completes, on its line, with nothing touched. (At the old yaw
// stiffness, 1000 N m/rad, 4 of the 12 touched the car at the start of the
// transport; without the casters turned before the dock, 5 touched it while
// docking.)
TEST(GarageExecutor, DocksAndTransportsAlongTheLongAxisFromAnyCasterStateWithoutContact) {
  const std::array<std::array<double, 2>, 12> starts{{{0, 0}, {20, -150}, {90, 90}, {45, 45}, {-30, 150}, {170, -170},
                                                      {60, -120}, {120, 120}, {-100, -100}, {10, 10}, {-60, -60},
                                                      {135, -45}}};
  double worst_off = 0, worst_heading = 0, worst_end = 0, worst_preload = 0;
  for (const auto& st : starts) {
    SCOPED_TRACE("casters at " + std::to_string(st[0]) + ", " + std::to_string(st[1]) + " deg");
    DockedPair pair({st[0] * M_PI / 180, st[1] * M_PI / 180});
    pair.dock();
    PairRig& rig = pair.rig;
    pair.end = {};
    rig.submit(0, StepKind::kLift, {}, -1, "1:lift");
    rig.submit(1, StepKind::kLift, {}, -1, "1:lift");
    ASSERT_TRUE(pair.runUntilBothEnd(rig.t() + 5.0));
    ASSERT_TRUE(rig.world->carCarried(0));
    pair.end = {};
    const double start = rig.t() + 0.5;
    rig.submit(0, StepKind::kTransport, straight(pair.car, pair.car.z(), 6.0, 0.6, 0.25), start, "1:transport");
    rig.submit(1, StepKind::kTransport, {}, start, "1:transport");
    while (rig.t() < start - 1e-9) rig.step();
    for (int i = 0; i < 2; ++i) worst_preload = std::max(worst_preload, rig.world->sensorWrench(i).head<2>().norm());
    double off_line = 0, heading = 0;
    while (rig.t() < start + 40 && !(pair.end[0] && pair.end[1])) {
      rig.step();
      pair.events();
      const Vec3 c = rig.world->carPose(0);
      off_line = std::max(off_line, std::abs(c.x() - pair.car.x()));
      heading = std::max(heading, std::abs(std::remainder(c.z() - pair.car.z(), 2 * M_PI)));
    }
    ASSERT_TRUE(pair.end[0] && pair.end[1]);
    EXPECT_EQ(pair.end[0]->kind, StepEvent::kCompleted) << pair.end[0]->reason.data();
    EXPECT_EQ(pair.end[1]->kind, StepEvent::kCompleted) << pair.end[1]->reason.data();
    EXPECT_LT(off_line, 0.02);
    EXPECT_LT(heading, 1.0 * M_PI / 180);
    // Where the car ends along the move when the step ends: up to 6.6 cm
    // past the path's end here (the car still settling; the garage's parks
    // are checked at the slot, after the lowering, in the e2e tests).
    const double end_err = std::abs(rig.world->carPose(0).y() - (pair.car.y() + 6.0));
    EXPECT_LT(end_err, 0.08);
    for (const auto& c : rig.world->contacts()) ADD_FAILURE() << "contact at t=" << c.t << ": " << c.a << " / " << c.b;
    worst_off = std::max(worst_off, off_line);
    worst_heading = std::max(worst_heading, heading);
    worst_end = std::max(worst_end, end_err);
  }
  std::cout << "12 docked starts: off the line at most " << worst_off * 1000 << " mm, heading " << worst_heading * 180 / M_PI
            << " deg, the car's end " << worst_end * 1000 << " mm from the path's; force on a robot at the start "
            << worst_preload << " N\n";
}

namespace {
/// A move of `dist` along the car's own axis (`sign` +1 forward, -1 back)
/// turning at curvature `kappa` (1/m, left positive) as it goes,
/// trapezoidal at `v`, `a`; samples every 0.1 s.
std::vector<TrajPoint> bend(const Vec3& p0, double sign, double kappa, double dist, double v, double a) {
  const Trapezoid pr(dist, v, a);
  auto at = [&](double s) -> Vec3 {
    const double th = p0.z() + sign * kappa * s;
    if (std::abs(kappa) < 1e-12) return {p0.x() + sign * s * std::cos(p0.z()), p0.y() + sign * s * std::sin(p0.z()), th};
    const double R = 1.0 / kappa;
    return {p0.x() + R * (std::sin(th) - std::sin(p0.z())), p0.y() - R * (std::cos(th) - std::cos(p0.z())), th};
  };
  std::vector<TrajPoint> out;
  for (double t = 0;; t += 0.1) {
    double s, sp;
    pr.at(t, s, sp);
    const Vec3 p = at(s);
    const double dir = p.z() + (sign < 0 ? M_PI : 0.0);
    out.push_back({t, p.x(), p.y(), p.z(), sp * std::cos(dir), sp * std::sin(dir), sign * kappa * sp});
    if (t >= pr.T) break;
  }
  return out;
}
}  // namespace

// The same docked start, and moves along the car that bend either way from
// their first centimetre (curvature 0.15 /m, forwards and backwards), each
// from the 12 caster states: every robot's body stays within 3.5 degrees of
// its car's heading, and nothing touches. What turns a robot against its
// car is its coupling: a robot pulls along the car from 1.5 m to its side,
// and the torsion of its coupling (5000 N m/rad) takes most of that lever's
// moment, up to about 236 N m at the start and the end of a bend (2.7
// degrees). With the first 5 cm dock gap a robot's corner, 1.15 m out,
// touched the car at 2.5 degrees: 26 of these 72 did; with 10 cm none.
TEST(GarageExecutor, BendingTransportsKeepEachRobotParallelToItsCar) {
  const std::array<std::array<double, 2>, 12> starts{{{0, 0}, {20, -150}, {90, 90}, {45, 45}, {-30, 150}, {170, -170},
                                                      {60, -120}, {120, 120}, {-100, -100}, {10, 10}, {-60, -60},
                                                      {135, -45}}};
  struct Move {
    double sign, kappa;
  };
  const std::array<Move, 6> moves{{{1, 0}, {-1, 0}, {1, 0.15}, {-1, 0.15}, {1, -0.15}, {-1, -0.15}}};
  const double k_theta = icart::sim::GarageWorldOptions{}.coupling.stiffness.z();
  double worst = 0;
  for (const auto& mv : moves) {
    double worst_move = 0;
    for (const auto& st : starts) {
      SCOPED_TRACE("move " + std::to_string(mv.sign) + " curvature " + std::to_string(mv.kappa) + ", casters at " +
                   std::to_string(st[0]) + ", " + std::to_string(st[1]) + " deg");
      DockedPair pair({st[0] * M_PI / 180, st[1] * M_PI / 180}, Vec3(20.0, 8.9, M_PI / 2));
      pair.dock();
      PairRig& rig = pair.rig;
      pair.end = {};
      rig.submit(0, StepKind::kLift, {}, -1, "1:lift");
      rig.submit(1, StepKind::kLift, {}, -1, "1:lift");
      ASSERT_TRUE(pair.runUntilBothEnd(rig.t() + 5.0));
      pair.end = {};
      const double start = rig.t() + 0.5;
      rig.submit(0, StepKind::kTransport, bend(pair.car, mv.sign, mv.kappa, 3.0, 0.6, 0.25), start, "1:transport");
      rig.submit(1, StepKind::kTransport, {}, start, "1:transport");
      double yaw = 0;
      while (rig.t() < start + 30 && !(pair.end[0] && pair.end[1])) {
        rig.step();
        pair.events();
        const Vec3 c = rig.world->carPose(0);
        for (int i = 0; i < 2; ++i)
          yaw = std::max(yaw, std::abs(std::remainder(rig.world->basePose(i).z() - c.z(), 2 * M_PI)));
      }
      ASSERT_TRUE(pair.end[0] && pair.end[1]);
      EXPECT_EQ(pair.end[0]->kind, StepEvent::kCompleted) << pair.end[0]->reason.data();
      EXPECT_EQ(pair.end[1]->kind, StepEvent::kCompleted) << pair.end[1]->reason.data();
      EXPECT_LT(yaw, 3.5 * M_PI / 180);
      for (const auto& c : rig.world->contacts()) ADD_FAILURE() << "contact at t=" << c.t << ": " << c.a << " / " << c.b;
      worst_move = std::max(worst_move, yaw);
    }
    std::printf("move %+.0f, curvature %+.2f /m: a robot's body at most %.2f deg off its car's heading (%.0f N m)\n",
                mv.sign, mv.kappa, worst_move * 180 / M_PI, worst_move * k_theta);
    worst = std::max(worst, worst_move);
  }
  std::printf("72 bending transports: at most %.2f deg\n", worst * 180 / M_PI);
}
