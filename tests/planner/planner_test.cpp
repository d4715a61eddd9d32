// Job planning on the demo garage: every status, every returned plan re-validated by an
// independent dense FCL sweep, timing limits, and two jobs through the one aisle.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <limits>

#include "icart/planner/planner.hpp"
#include "sweep.hpp"

using namespace icart;
using namespace std::chrono_literals;
using layout::Box;
using layout::Pose2;
using Clock = std::chrono::steady_clock;

namespace {

layout::Layout load(const char* name) {
  const char* d = std::getenv("ICART_SOURCE_DIR");
  return layout::load_layout(std::string(d ? d : ".") + "/garages/" + name);
}

const layout::Layout& demo() {
  static const layout::Layout L = load("demo.json");
  return L;
}

planner::JobRequest job(const layout::Layout& L, const std::string& id, planner::JobKind kind, const std::string& slot,
                        const std::string& bay, const layout::RobotPair& pair) {
  planner::JobRequest r;
  r.job_id = id;
  r.kind = kind;
  r.slot_id = slot;
  r.bay_id = bay;
  r.car = {4.6, 1.8, 2.7, 1.5};
  for (int i = 0; i < 2; ++i) {
    const Pose2 h = L.home_of(pair.robots[i]);
    r.robots[static_cast<std::size_t>(i)] = {pair.robots[i], h, h};
  }
  r.deadline = Clock::now() + 5s;
  return r;
}

std::vector<Box> robot_fp(const layout::Layout& L) { return {Box{{0, 0, 0}, L.robot.length, L.robot.width}}; }

// A world with nothing but the bay's footprint (and the outline): a sweep against it tells
// whether a trajectory enters the bay.
sweep::World sweep_bay(const layout::Layout& L, const std::string& bay_id) {
  const auto* b = L.find_bay(bay_id);
  sweep::World w{L.outline_min, L.outline_max, {}};
  w.add(Box{b->pose, b->length, b->width});
  return w;
}

// Re-validates a found plan against its own FCL world at 1 cm: approaches with the car at
// its pick-up pose, the transport with the car and both robots, the returns with the car
// at its drop-off pose; checks rest at both ends, limits and the docking geometry.
void expect_valid(const planner::Planner& P, const planner::JobRequest& req, const planner::JobPlan& plan,
                  const std::vector<std::string>& parked) {
  ASSERT_TRUE(plan.found()) << planner::to_string(plan.status) << " " << planner::to_string(plan.failed_part) << " " << plan.failed_robot << ": " << plan.message;
  const auto& L = P.layout();
  const bool park = req.kind == planner::JobKind::Park;
  const auto* slot = L.find_slot(req.slot_id);
  const auto* bay = L.find_bay(req.bay_id);
  const layout::CarSpec car = req.car;
  const Pose2 from = park ? bay->pose : slot->pose, to = park ? slot->pose : bay->pose;
  sweep::World base = sweep::static_world(L);
  for (const auto& s : parked)
    if (s != req.slot_id) base.add(layout::car_box(L.max_car, L.find_slot(s)->pose));
  for (const auto& p : req.standing_robots) base.add(layout::robot_box(L.robot, p));
  for (const auto& c : req.extra_cars) base.add(layout::car_box(c.car, c.pose));
  sweep::World app = base, ret = base;
  app.add(layout::car_box(car, from));
  ret.add(layout::car_box(car, to));
  const auto parts = layout::assembly_parts(L.robot, car, {0, 0, 0});
  EXPECT_LT(sweep::first_collision(base, plan.transport, {parts.begin(), parts.end()}), 0);
  for (const auto& rp : plan.robots) {
    EXPECT_LT(sweep::first_collision(app, rp.approach, robot_fp(L)), 0) << rp.robot_id;
    EXPECT_LT(sweep::first_collision(ret, rp.ret, robot_fp(L)), 0) << rp.robot_id;
    // Ends docked, after a straight sideways insertion from the pre-dock pose.
    const auto& ap = rp.approach_path;
    ASSERT_GE(ap.size(), 2u);
    const Pose2 docked = layout::compose(from, rp.dock_offset);
    EXPECT_NEAR(ap.back().x, docked.x, 1e-9);
    EXPECT_NEAR(ap.back().y, docked.y, 1e-9);
    const Pose2 pre = ap[ap.size() - 2];
    const double lateral = -(pre.x - docked.x) * std::sin(from.theta) + (pre.y - docked.y) * std::cos(from.theta);
    EXPECT_NEAR(std::abs(lateral), L.robot.insertion, 1e-9);
    EXPECT_NEAR(layout::wrap_angle(pre.theta - from.theta), 0, 1e-9);
    // Docked pose = transport (+) offset, and the return starts there.
    const auto s0 = layout::sample(rp.docked, plan.transport.end_time());
    const Pose2 expect = layout::compose(to, rp.dock_offset);
    EXPECT_NEAR(s0.pose.x, expect.x, 1e-6);
    EXPECT_NEAR(s0.pose.y, expect.y, 1e-6);
    EXPECT_NEAR(rp.ret.samples.front().x, expect.x, 1e-6);
    // Ends at rest, within the limits, in order.
    for (const auto* tr : {&rp.approach, &rp.ret}) {
      const auto& a = tr->samples.front();
      const auto& b = tr->samples.back();
      EXPECT_EQ(a.vx, 0);
      EXPECT_EQ(a.ax, 0);
      EXPECT_EQ(b.vx, 0);
      EXPECT_EQ(b.vy, 0);
      EXPECT_EQ(b.ay, 0);
      for (const auto& s : tr->samples) {
        EXPECT_LE(std::hypot(s.vx, s.vy), L.robot.max_speed + 1e-9);
        EXPECT_LE(std::hypot(s.ax, s.ay), L.robot.max_accel + 1e-9);
        EXPECT_LE(std::abs(s.omega), L.robot.max_yaw_rate + 1e-9);
      }
    }
    EXPECT_LE(rp.approach.end_time(), plan.transport.start_time() + 1e-9);
    EXPECT_GE(rp.ret.start_time(), plan.transport.end_time() - 1e-9);
    const auto& start = req.robots[0].id == rp.robot_id ? req.robots[0] : req.robots[1];
    EXPECT_NEAR(rp.ret.samples.back().x, start.home.x, 1e-9);
    EXPECT_NEAR(rp.ret.samples.back().y, start.home.y, 1e-9);
    EXPECT_NEAR(rp.approach.samples.front().x, start.pose.x, 1e-9);
  }
  for (const auto& s : plan.transport.samples) {
    EXPECT_LE(std::hypot(s.vx, s.vy), L.transport.max_speed + 1e-9);
    EXPECT_LE(std::hypot(s.ax, s.ay), L.transport.max_accel + 1e-9);
  }
  EXPECT_EQ(plan.segments.size(), 5u);
  EXPECT_EQ(plan.reservations.size(), 6u);
}

}  // namespace

TEST(PlanJob, ParkIsFoundAndValid) {
  planner::Planner P(demo());
  std::vector<std::string> parked{"A04", "A06", "B05", "B01"};
  for (const auto& s : parked) P.park_car(s, demo().max_car);
  auto req = job(demo(), "j1", planner::JobKind::Park, "A05", "IN1", demo().pairs[0]);
  req.standing_robots = {demo().home_of("R3"), demo().home_of("R4")};
  planner::ReservationTable table;
  const auto plan = P.plan_job(req, table);
  expect_valid(P, req, plan, parked);
  EXPECT_EQ(plan.status, planner::Status::Found);
  EXPECT_FALSE(table.commit(plan.reservations).has_value());
  // Trajectories survive the wire format.
  const auto back = layout::trajectory_from_json(layout::to_json(plan.transport));
  EXPECT_EQ(back.samples.size(), plan.transport.samples.size());
}

TEST(PlanJob, RetrieveIsFoundAndValid) {
  planner::Planner P(demo());
  std::vector<std::string> parked{"B03", "B04", "B05", "A03"};
  for (const auto& s : parked) P.park_car(s, demo().max_car);
  auto req = job(demo(), "j2", planner::JobKind::Retrieve, "B04", "OUT1", demo().pairs[1]);
  req.car = demo().max_car;
  planner::ReservationTable table;
  const auto plan = P.plan_job(req, table);
  expect_valid(P, req, plan, parked);
}

TEST(PlanJob, InvalidStartStatuses) {
  planner::Planner P(demo());
  planner::ReservationTable table;
  auto req = job(demo(), "j", planner::JobKind::Park, "A05", "IN1", demo().pairs[0]);
  req.robots[0].pose = {49, 1.5, 0};  // inside the ramp's no-go zone
  auto plan = P.plan_job(req, table);
  EXPECT_EQ(plan.status, planner::Status::InvalidStart);
  EXPECT_EQ(plan.failed_part, planner::Part::Approach);
  EXPECT_EQ(plan.failed_robot, "R1");
  req.robots[0].pose = {-3, 5, 0};  // outside the garage
  EXPECT_EQ(P.plan_job(req, table).status, planner::Status::InvalidStart);
  // Not-a-number poses are refused, not planned with.
  req.robots[0].pose = {std::nan(""), 5, 0};
  EXPECT_EQ(P.plan_job(req, table).status, planner::Status::InvalidStart);
  req.robots[0].pose = demo().home_of("R1");
  req.standing_robots = {{1, std::numeric_limits<double>::infinity(), 0}};
  EXPECT_EQ(P.plan_job(req, table).status, planner::Status::InvalidStart);
  req.standing_robots.clear();
  // Retrieving from an empty slot.
  auto r2 = job(demo(), "j", planner::JobKind::Retrieve, "A07", "OUT1", demo().pairs[0]);
  plan = P.plan_job(r2, table);
  EXPECT_EQ(plan.status, planner::Status::InvalidStart);
  EXPECT_NE(plan.message.find("no car in slot 'A07'"), std::string::npos);
  EXPECT_TRUE(plan.transport.empty());
  EXPECT_TRUE(plan.reservations.empty());
}

TEST(PlanJob, InvalidGoalStatuses) {
  planner::Planner P(demo());
  planner::ReservationTable table;
  P.park_car("A05", demo().max_car);
  auto req = job(demo(), "j", planner::JobKind::Park, "A05", "IN1", demo().pairs[0]);
  auto plan = P.plan_job(req, table);
  EXPECT_EQ(plan.status, planner::Status::InvalidGoal);
  EXPECT_NE(plan.message.find("occupied"), std::string::npos);
  req.slot_id = "Z99";
  EXPECT_EQ(P.plan_job(req, table).status, planner::Status::InvalidGoal);
  req.slot_id = "A06";
  req.car = {6.0, 2.0, 3.5, 1.7};  // larger than the garage takes
  EXPECT_EQ(P.plan_job(req, table).status, planner::Status::InvalidStart);
  // A standing robot parked on R1's home: the return cannot end there.
  req = job(demo(), "j", planner::JobKind::Park, "A06", "IN1", demo().pairs[0]);
  req.robots[0].pose = {5, 13.5, 0};
  req.standing_robots = {demo().home_of("R1")};
  plan = P.plan_job(req, table);
  EXPECT_EQ(plan.status, planner::Status::InvalidGoal);
  EXPECT_EQ(plan.failed_part, planner::Part::Return);
  EXPECT_EQ(plan.failed_robot, "R1");
}

TEST(PlanJob, NoPathNamesTheTransport) {
  planner::Planner P(demo());
  planner::ReservationTable table;
  // Three idle robots standing across the aisle (y 5.4..12.4) at x = 30 and cars parked on
  // both sides of them wall off the east of the garage for the carried assembly.
  for (const char* s : {"A06", "A07", "B06", "B07"}) P.park_car(s, demo().max_car);
  auto req = job(demo(), "j", planner::JobKind::Park, "A10", "IN1", demo().pairs[0]);
  req.standing_robots = {{30, 6.6, M_PI / 2}, {30, 8.9, M_PI / 2}, {30, 11.2, M_PI / 2}};
  const auto t0 = Clock::now();
  const auto plan = P.plan_job(req, table);
  EXPECT_EQ(plan.status, planner::Status::NoPath) << plan.message;
  EXPECT_EQ(plan.failed_part, planner::Part::Transport);
  EXPECT_NE(plan.message.find("the transport"), std::string::npos);
  EXPECT_LT(Clock::now() - t0, 3s);
}

TEST(PlanJob, TimeoutNeverHangs) {
  planner::Planner P(demo());
  planner::ReservationTable table;
  auto req = job(demo(), "j", planner::JobKind::Park, "A10", "IN1", demo().pairs[0]);
  req.deadline = Clock::now() - 1ms;
  EXPECT_EQ(P.plan_job(req, table).status, planner::Status::Timeout);
  // A deadline that runs out mid-search, on the large garage with a cold roadmap.
  planner::Planner big(load("large.json"));
  const auto& L = big.layout();
  auto r2 = job(L, "j", planner::JobKind::Park, "H26", "IN1", L.pairs[0]);
  r2.deadline = Clock::now() + 2ms;
  const auto t0 = Clock::now();
  const auto plan = big.plan_job(r2, table);
  EXPECT_EQ(plan.status, planner::Status::Timeout) << plan.message;
  // Not a speed target: the cold roadmap alone takes about 1 s here, so a
  // planner that ignored the deadline could not return this soon, while a
  // loaded CI machine still has ample margin.
  EXPECT_LT(Clock::now() - t0, 1500ms);
  EXPECT_TRUE(plan.reservations.empty());
}

TEST(PlanJob, TwoJobsThroughTheOneAisle) {
  planner::Planner P(demo());
  const auto& L = demo();
  std::vector<std::string> parked{"A01", "B01", "B10", "A09"};
  for (const auto& s : parked) P.park_car(s, L.max_car);
  planner::ReservationTable table;
  // Job A parks from the west bay into A10 at the east end; job B, with the other pair,
  // fetches the car from B01 at the west end to the east exit, both along the one aisle.
  auto a = job(L, "A", planner::JobKind::Park, "A10", "IN1", L.pairs[0]);
  a.standing_robots = {L.home_of("R3"), L.home_of("R4")};
  const auto pa = P.plan_job(a, table);
  expect_valid(P, a, pa, parked);
  ASSERT_FALSE(table.commit(pa.reservations).has_value());

  auto b = job(L, "B", planner::JobKind::Retrieve, "B01", "OUT1", L.pairs[1]);
  b.car = L.max_car;
  // Planned without knowing about A, B would run into it...
  planner::ReservationTable empty;
  const auto blind = P.plan_job(b, empty);
  ASSERT_TRUE(blind.found());
  planner::ReservationTable check = table;
  EXPECT_TRUE(check.commit(blind.reservations).has_value());
  // ...planned against A's reservations it waits or detours and stays clear of A.
  const auto pb = P.plan_job(b, table);
  ASSERT_TRUE(pb.found()) << pb.message;
  expect_valid(P, b, pb, parked);
  double waited = 0;
  for (const auto& s : pb.segments) waited += s.wait_s;
  EXPECT_GT(waited, 0.0);
  EXPECT_FALSE(table.commit(pb.reservations).has_value());
  // Independent check: no footprint of A overlaps one of B at the same instant (1 cm steps).
  const double t_end = std::max(pa.robots[0].ret.end_time(), pb.robots[0].ret.end_time()) + 5;
  int overlaps = 0;
  for (double t = 0; t < t_end; t += 0.05)
    for (const auto& ra : pa.reservations)
      for (const auto& rb : pb.reservations)
        for (const auto& x : ra.at(t))
          for (const auto& y : rb.at(t)) overlaps += layout::overlaps(x, y);
  EXPECT_EQ(overlaps, 0);
  // Releasing A lets B go without waiting.
  EXPECT_EQ(table.release("A"), pa.reservations.size());
  table.release("B");
  const auto pb2 = P.plan_job(b, table);
  ASSERT_TRUE(pb2.found());
  double waited2 = 0;
  for (const auto& s : pb2.segments) waited2 += s.wait_s;
  EXPECT_LT(waited2, waited);
}

TEST(PlanJob, OmplRrtConnectPlansAreValidToo) {
  // The OMPL fallback on its own (what runs when the lattice finds nothing): RRTConnect on
  // SE(2) with range 2 m and 0.05 m checks, shortcut, validated the same way.
  planner::PlannerOptions o;
  o.method = planner::Method::RrtConnect;
  planner::Planner P(demo(), o);
  std::vector<std::string> parked{"A04", "A06", "B05"};
  for (const auto& s : parked) P.park_car(s, demo().max_car);
  auto req = job(demo(), "j", planner::JobKind::Park, "A05", "IN1", demo().pairs[0]);
  req.deadline = Clock::now() + 20s;
  planner::ReservationTable table;
  const auto plan = P.plan_job(req, table);
  expect_valid(P, req, plan, parked);
  for (const auto& s : plan.segments) EXPECT_EQ(s.method, "rrtconnect");
}

TEST(PlanJob, DetoursAroundAPlaceReservedForGood) {
  planner::Planner P(demo());
  const auto& L = demo();
  for (const char* sl : {"A06", "A07", "B06", "B07"}) P.park_car(sl, L.max_car);
  auto req = job(L, "B", planner::JobKind::Park, "A10", "IN1", L.pairs[0]);
  // Where R1's return crosses x = 30 when nothing is reserved.
  planner::ReservationTable empty;
  const auto free_plan = P.plan_job(req, empty);
  ASSERT_TRUE(free_plan.found());
  auto y_at_30 = [](const layout::Trajectory& tr) {
    for (const auto& smp : tr.samples)
      if (std::abs(smp.x - 30) < 0.1) return smp.y;
    return std::numeric_limits<double>::quiet_NaN();
  };
  const double y0 = y_at_30(free_plan.robots[0].ret);
  ASSERT_FALSE(std::isnan(y0));
  // Another job's robot will stand right there for good (until its job is released):
  // waiting cannot help, the return must go around it.
  planner::ReservationTable table;
  planner::Reservation hold{"X", "R9 parked in the aisle", {}, {Box{{0, 0, 0}, L.robot.length, L.robot.width}}, 0,
                            std::numeric_limits<double>::infinity()};
  layout::TrajectorySample s;
  s.x = 30;
  s.y = y0;
  hold.trajectory.samples.push_back(s);
  ASSERT_FALSE(table.commit({hold}).has_value());
  const auto plan = P.plan_job(req, table);
  ASSERT_TRUE(plan.found()) << plan.message;
  EXPECT_FALSE(table.commit(plan.reservations).has_value());
  const double y1 = y_at_30(plan.robots[0].ret);
  ASSERT_FALSE(std::isnan(y1));
  EXPECT_GT(std::abs(y1 - y0), L.robot.width + 0.2) << y0 << " -> " << y1;
}

namespace {
double total_length(const planner::JobPlan& p) {
  double m = 0;
  for (const auto& s : p.segments) m += s.length_m;
  return m;
}
double end_time(const planner::JobPlan& p) {
  return std::max(p.robots[0].ret.end_time(), p.robots[1].ret.end_time());
}
const planner::RobotPlan& plan_of(const planner::JobPlan& p, const std::string& id) {
  return p.robots[0].robot_id == id ? p.robots[0] : p.robots[1];
}
// The same plan for each robot, whatever the order of the request.
void expect_same(const planner::JobPlan& a, const planner::JobPlan& b, const std::string& what) {
  EXPECT_DOUBLE_EQ(total_length(a), total_length(b)) << what;
  EXPECT_DOUBLE_EQ(end_time(a), end_time(b)) << what;
  for (const auto& ra : a.robots) {
    const auto& rb = plan_of(b, ra.robot_id);
    EXPECT_EQ(ra.side, rb.side) << what << " " << ra.robot_id;
    EXPECT_DOUBLE_EQ(ra.approach.start_time(), rb.approach.start_time()) << what << " " << ra.robot_id;
    EXPECT_DOUBLE_EQ(ra.approach.end_time(), rb.approach.end_time()) << what << " " << ra.robot_id;
    EXPECT_DOUBLE_EQ(ra.ret.start_time(), rb.ret.start_time()) << what << " " << ra.robot_id;
    EXPECT_DOUBLE_EQ(ra.ret.end_time(), rb.ret.end_time()) << what << " " << ra.robot_id;
    EXPECT_EQ(ra.approach_path.size(), rb.approach_path.size()) << what << " " << ra.robot_id;
    EXPECT_EQ(ra.return_path.size(), rb.return_path.size()) << what << " " << ra.robot_id;
  }
}
}  // namespace

TEST(PlanJob, RobotOrderDoesNotChangeThePlan) {
  // Pair P2's homes are a pocket beside the ramp with H3 behind H4: R4 must leave first
  // and R3 come back first, whichever way round the caller lists them.
  const auto& L = demo();
  planner::Planner P(L);
  const std::vector<std::vector<std::string>> fills{{}, {"A04", "A06", "B05", "B01"}};
  for (const auto& parked : fills) {
    for (const auto& s : L.slots) P.remove_car(s.id);
    for (const auto& s : parked) P.park_car(s, L.max_car);
    for (const char* slot : {"A01", "A05", "B03", "A10"}) {
      auto req = job(L, "j", planner::JobKind::Park, slot, "IN1", L.pairs[1]);
      req.standing_robots = {L.home_of("R1"), L.home_of("R2")};
      auto swapped = req;
      std::swap(swapped.robots[0], swapped.robots[1]);
      planner::ReservationTable table;
      const auto a = P.plan_job(req, table);
      const auto b = P.plan_job(swapped, table);
      expect_valid(P, req, a, parked);
      expect_valid(P, swapped, b, parked);
      if (!a.found() || !b.found()) continue;
      expect_same(a, b, slot);
      // The plan lists the robots in the request's order.
      EXPECT_EQ(a.robots[0].robot_id, "R3");
      EXPECT_EQ(b.robots[0].robot_id, "R4");
    }
  }
  // Robots away from home, and a retrieve.
  P.park_car("B04", L.max_car);
  auto req = job(L, "k", planner::JobKind::Retrieve, "B04", "OUT1", L.pairs[0]);
  req.car = L.max_car;
  req.robots[0].pose = {30, 8, 0.3};
  req.robots[1].pose = {20, 9, M_PI / 2};
  auto swapped = req;
  std::swap(swapped.robots[0], swapped.robots[1]);
  planner::ReservationTable table;
  const auto a = P.plan_job(req, table);
  const auto b = P.plan_job(swapped, table);
  std::vector<std::string> parked{"A04", "A06", "B05", "B01", "B04"};
  expect_valid(P, req, a, parked);
  expect_valid(P, swapped, b, parked);
  ASSERT_TRUE(a.found() && b.found());
  expect_same(a, b, "retrieve B04");
  // Both robots start in the aisle next to the bay, one behind the other.
  P.remove_car("B04");
  auto near = job(L, "m", planner::JobKind::Park, "A03", "IN1", L.pairs[0]);
  near.robots[0].pose = {9.5, 8.9, M_PI / 2};
  near.robots[1].pose = {11.5, 8.9, M_PI / 2};
  auto near_swapped = near;
  std::swap(near_swapped.robots[0], near_swapped.robots[1]);
  const auto c = P.plan_job(near, table);
  const auto e = P.plan_job(near_swapped, table);
  expect_valid(P, near, c, {"A04", "A06", "B05", "B01"});
  expect_valid(P, near_swapped, e, {"A04", "A06", "B05", "B01"});
  ASSERT_TRUE(c.found() && e.found());
  expect_same(c, e, "park A03 from the aisle");
}

TEST(PlanJob, TriesTheOtherSideAssignmentWhenTheCheaperFails) {
  // Standing robots north and south of the exit bay, with the car set down there, wall the
  // bay's east side (and the home pocket) off from the rest of the garage. R2 lives in the
  // pocket (home H3), R1 in the west: R2 must dock on the car's right (east) side. Their
  // starts make the other assignment the cheaper by straight-line distance, so the planner
  // has to try it, fail, and take this one.
  const auto& L = demo();
  planner::Planner P(L);
  P.park_car("A05", L.max_car);
  auto req = job(L, "j", planner::JobKind::Retrieve, "A05", "OUT1", L.pairs[0]);
  req.car = L.max_car;
  req.robots[0].pose = {40, 8, M_PI / 2};  // R1, east of the slot
  req.robots[1].pose = {16, 8, M_PI / 2};  // R2, west of the slot
  req.robots[1].home = L.home_of("R3");
  const auto* out = L.find_bay("OUT1");
  for (double y : {2.85, 5.15, 12.65, 14.95, 17.25}) req.standing_robots.push_back({out->pose.x, y, M_PI / 2});
  // The premise: the documented cost (straight lines, starts -> pre-dock poses at the
  // slot, pre-dock poses at the bay -> homes) prefers R1 on the right (-1).
  const double pre = layout::dock_offset(L.robot, req.car) + L.robot.insertion;
  auto d = [](const Pose2& a, const Pose2& b) { return std::hypot(a.x - b.x, a.y - b.y); };
  const Pose2 slot = L.find_slot("A05")->pose, bay = out->pose;
  auto cost = [&](int side_r1) {
    return d(req.robots[0].pose, layout::compose(slot, {0, side_r1 * pre, 0})) +
           d(req.robots[1].pose, layout::compose(slot, {0, -side_r1 * pre, 0})) +
           d(layout::compose(bay, {0, side_r1 * pre, 0}), req.robots[0].home) +
           d(layout::compose(bay, {0, -side_r1 * pre, 0}), req.robots[1].home);
  };
  ASSERT_LT(cost(-1), cost(+1));
  planner::ReservationTable table;
  const auto plan = P.plan_job(req, table);
  expect_valid(P, req, plan, {"A05"});
  ASSERT_TRUE(plan.found());
  EXPECT_EQ(plan_of(plan, "R1").side, +1);
  EXPECT_EQ(plan_of(plan, "R2").side, -1);
  auto swapped = req;
  std::swap(swapped.robots[0], swapped.robots[1]);
  const auto again = P.plan_job(swapped, table);
  ASSERT_TRUE(again.found());
  EXPECT_DOUBLE_EQ(total_length(plan), total_length(again));
}

TEST(PlanJob, ExtraCarsAreObstaclesForEveryPart) {
  const auto& L = demo();
  planner::Planner P(L);
  const std::vector<std::string> parked{"A04", "B05"};
  for (const auto& s : parked) P.park_car(s, L.max_car);
  auto req = job(L, "j", planner::JobKind::Park, "A10", "IN1", L.pairs[0]);
  req.standing_robots = {L.home_of("R3"), L.home_of("R4")};
  planner::ReservationTable table;
  const auto free_plan = P.plan_job(req, table);
  expect_valid(P, req, free_plan, parked);
  // A car stranded mid-aisle where the transport passed, lying along the aisle.
  auto y_at = [](const layout::Trajectory& tr, double x) {
    for (const auto& smp : tr.samples)
      if (std::abs(smp.x - x) < 0.1) return smp.y;
    return std::numeric_limits<double>::quiet_NaN();
  };
  const double y0 = y_at(free_plan.transport, 30);
  ASSERT_FALSE(std::isnan(y0));
  const planner::CarObstacle stranded{{4.6, 1.8, 2.7, 1.5}, {30, 6.6, 0}};
  ASSERT_TRUE(layout::overlaps(layout::car_box(stranded.car, stranded.pose),
                               layout::car_box(req.car, {30, y0, free_plan.transport.samples.front().theta})));
  req.extra_cars = {stranded};
  const auto plan = P.plan_job(req, table);
  expect_valid(P, req, plan, parked);  // its own FCL world has the stranded car in it
  ASSERT_TRUE(plan.found()) << plan.message;
  const double y1 = y_at(plan.transport, 30);
  ASSERT_FALSE(std::isnan(y1));
  EXPECT_GT(y1, y0 + 0.5);  // passes north of it
  // The planner's FCL world itself has no such car (it is the request's alone).
  EXPECT_TRUE(P.footprint_free({layout::car_box(stranded.car, stranded.pose)}));

  // On a robot's start, on the slot, on a home: refused, nothing planned.
  auto on = [&](const Pose2& p) {
    auto r = req;
    r.extra_cars = {{{4.6, 1.8, 2.7, 1.5}, p}};
    return P.plan_job(r, table);
  };
  auto r1 = on(req.robots[0].pose);
  EXPECT_EQ(r1.status, planner::Status::InvalidStart);
  EXPECT_EQ(r1.failed_robot, "R1");
  EXPECT_TRUE(r1.reservations.empty());
  EXPECT_EQ(on(L.find_slot("A10")->pose).status, planner::Status::InvalidGoal);
  EXPECT_EQ(on(L.find_bay("IN1")->pose).status, planner::Status::InvalidStart);
  auto home = req;
  home.robots[0].pose = {5, 13.5, 0};
  home.extra_cars = {{{2.0, 1.0, 1.2, 0.8}, {0.9, 1.3, M_PI / 2}}};  // a small car on H1 only, clear of R2 on H2
  const auto h = P.plan_job(home, table);
  EXPECT_EQ(h.status, planner::Status::InvalidGoal);
  EXPECT_EQ(h.failed_part, planner::Part::Return);
  // Bad extra cars are refused with their index.
  auto bad = req;
  bad.extra_cars = {stranded, {{4.6, 1.8, 2.7, 1.5}, {std::nan(""), 8, 0}}};
  auto b = P.plan_job(bad, table);
  EXPECT_EQ(b.status, planner::Status::InvalidStart);
  EXPECT_NE(b.message.find("extra car 1"), std::string::npos) << b.message;
  bad.extra_cars = {{{0.0, 1.8, 2.7, 1.5}, {30, 8, 0}}};
  EXPECT_EQ(P.plan_job(bad, table).status, planner::Status::InvalidStart);
}

namespace {
// Job A planned and committed on the demo garage with `parked` cars: the first of two jobs.
planner::JobPlan first_job(planner::Planner& P, planner::ReservationTable& table, const std::vector<std::string>& parked,
                           const std::string& slot, const layout::RobotPair& pair) {
  for (const auto& s : parked) P.park_car(s, P.layout().max_car);
  auto pa = P.plan_job(job(P.layout(), "A", planner::JobKind::Park, slot, "IN1", pair), table);
  EXPECT_TRUE(pa.found()) << pa.message;
  EXPECT_FALSE(table.commit(pa.reservations).has_value());
  return pa;
}
// A job's reservations as the server's re-timing moves them when the job runs `s` seconds
// late (s < 0: early): trajectories later as a whole, finite holds with them, hold_from kept.
std::vector<planner::Reservation> shifted_by(std::vector<planner::Reservation> job, double s) {
  for (auto& r : job) {
    r.trajectory = layout::shifted(r.trajectory, s);
    if (std::isfinite(r.hold_until)) r.hold_until += s;
  }
  return job;
}
}  // namespace

TEST(PlanJob, NewPlanStaysClearOfReservationsShiftedByTheTimeClearance) {
  // Job A (P1) parks into A10 at the east end; job B (P2, homes in the east) parks from
  // the west bay into B01 and has to pass A's returns in the aisle. Flush against A's
  // motions, B's plan conflicted with A running 1 s late (R2's return, t ~ 110 s).
  const auto& L = demo();
  planner::Planner P(L);
  ASSERT_EQ(P.options().time_clearance, 2.0);
  const std::vector<std::string> parked{"A04", "B05"};
  planner::ReservationTable table;
  const auto pa = first_job(P, table, parked, "A10", L.pairs[0]);
  ASSERT_TRUE(pa.found());
  auto b = job(L, "B", planner::JobKind::Park, "B01", "IN1", L.pairs[1]);
  const auto pb = P.plan_job(b, table);
  expect_valid(P, b, pb, parked);
  ASSERT_TRUE(pb.found());
  // A late or early by up to the clearance: B's plan still commits against it.
  for (double s = -2.0; s <= 2.0 + 1e-9; s += 0.5) {
    planner::ReservationTable moved;
    ASSERT_FALSE(moved.commit(shifted_by(pa.reservations, s)).has_value());
    const auto c = moved.commit(pb.reservations);
    EXPECT_FALSE(c.has_value()) << "A shifted by " << s << " s: conflict with " << c->label << " at " << c->time;
  }
  // The table's own check with the clearance agrees, and without it B is clear too.
  for (const auto& r : pb.reservations) {
    EXPECT_FALSE(table.first_conflict(r, "", 2.0).has_value()) << r.label;
    EXPECT_FALSE(table.first_conflict(r).has_value()) << r.label;
  }
  // With no clearance asked for, the planner places B flush again (and that plan fails
  // against A 1 s late: the gap this option closes).
  planner::PlannerOptions flush;
  flush.time_clearance = 0;
  planner::Planner Q(L, flush);
  for (const auto& s : parked) Q.park_car(s, L.max_car);
  const auto pf = Q.plan_job(b, table);
  ASSERT_TRUE(pf.found());
  bool conflicts = false;
  for (double s : {-1.0, 1.0}) {
    planner::ReservationTable moved;
    ASSERT_FALSE(moved.commit(shifted_by(pa.reservations, s)).has_value());
    conflicts = conflicts || moved.commit(pf.reservations).has_value();
  }
  EXPECT_TRUE(conflicts);
}

TEST(PlanJob, CarAtItsDropOffIsCheckedWhilePlanningNotOnlyAtCommit) {
  // Job A (P2, homes in the east) parks from the west bay into A10; its returns run east
  // through the exit bay's end of the aisle. Job B (P1) fetches the car in B04 to the exit
  // bay OUT1: its car, set down there before A's robots have passed, stays in their way.
  // Checked only at commit, B was "found" and then refused ("conflicts with job A (R3 return)").
  // Bays are free space here (with the default bays_for_cars, A's returns keep out of OUT1
  // and the car set down there meets nothing of A's: checked at the end).
  const auto& L = demo();
  planner::PlannerOptions free_bays;
  free_bays.bays_for_cars = false;
  planner::Planner P(L, free_bays);
  const std::vector<std::string> parked{"A04", "B05", "B04"};
  planner::ReservationTable table;
  const auto pa = first_job(P, table, parked, "A10", L.pairs[1]);
  ASSERT_TRUE(pa.found());
  auto b = job(L, "B", planner::JobKind::Retrieve, "B04", "OUT1", L.pairs[0]);
  b.car = L.max_car;
  const auto pb = P.plan_job(b, table);
  ASSERT_TRUE(pb.found()) << pb.message;
  expect_valid(P, b, pb, parked);
  // The plan commits as planned: the car at OUT1 arrives once A's robots are through.
  const auto c = planner::ReservationTable(table).commit(pb.reservations);
  EXPECT_FALSE(c.has_value()) << "conflicts with job " << c->job_id << " (" << c->label << ")";
  double last_a_pass = 0;  // A's robots leave the bay's surroundings for good
  const auto car_at = pb.reservations.back();
  ASSERT_EQ(car_at.label, "car at bay OUT1");
  for (const auto& r : pa.reservations) {
    for (const auto& smp : r.trajectory.samples) {
      for (const auto& x : r.at(smp.t))
        for (const auto& y : car_at.at(std::max(smp.t, car_at.begin())))
          if (layout::overlaps(layout::inflated(x, 0.15), y)) last_a_pass = std::max(last_a_pass, smp.t);
    }
  }
  EXPECT_GT(last_a_pass, 0.0);  // the premise: A's robots do cross the car's place in OUT1
  EXPECT_GT(pb.transport.end_time(), last_a_pass + 2.0 - 1e-6);
  // Nothing for the transport to wait for: it does not.
  planner::ReservationTable empty;
  const auto free_plan = P.plan_job(b, empty);
  ASSERT_TRUE(free_plan.found());
  EXPECT_LT(free_plan.transport.end_time(), last_a_pass);
  // With the bays kept for cars, A's robots never enter OUT1 and B's plan commits.
  planner::Planner K(L);
  planner::ReservationTable kt;
  const auto ka = first_job(K, kt, parked, "A10", L.pairs[1]);
  ASSERT_TRUE(ka.found());
  for (const auto& rp : ka.robots)
    EXPECT_LT(sweep::first_collision(sweep_bay(L, "OUT1"), rp.ret, robot_fp(L)), 0) << rp.robot_id;
  const auto kb = K.plan_job(b, kt);
  expect_valid(K, b, kb, parked);
  EXPECT_FALSE(planner::ReservationTable(kt).commit(kb.reservations).has_value());
}


TEST(PlanJob, ReturnsGoAroundAnEntryBayWhereTheNextCarMayStand) {
  // P1 parks from IN1 into B01; its robots live in the west corner below IN1, and their
  // shortest way home runs straight through IN1, where the next job's car may be set down
  // any time after this plan is made (the one-pair demo: R1 drove into car DEMO-03).
  const auto& L = demo();
  const auto b = job(L, "A", planner::JobKind::Park, "B01", "IN1", L.pairs[0]);
  const auto in1 = sweep_bay(L, "IN1");
  planner::ReservationTable table;
  planner::PlannerOptions free_bays;
  free_bays.bays_for_cars = false;
  planner::Planner Q(L, free_bays);
  const auto before = Q.plan_job(b, table);
  ASSERT_TRUE(before.found()) << before.message;
  bool crossed = false;  // the premise: with bays as free space, a return crosses IN1
  for (const auto& rp : before.robots) crossed = crossed || sweep::first_collision(in1, rp.ret, robot_fp(L)) >= 0;
  ASSERT_TRUE(crossed);
  planner::Planner P(L);
  const auto plan = P.plan_job(b, table);
  expect_valid(P, b, plan, {});
  for (const auto& rp : plan.robots) {
    EXPECT_LT(sweep::first_collision(in1, rp.ret, robot_fp(L)), 0) << rp.robot_id << " return enters IN1";
    EXPECT_LT(sweep::first_collision(sweep_bay(L, "OUT1"), rp.ret, robot_fp(L)), 0) << rp.robot_id;
    EXPECT_LT(sweep::first_collision(sweep_bay(L, "OUT1"), rp.approach, robot_fp(L)), 0) << rp.robot_id;
  }
}

TEST(PlanJob, AParksOwnApproachesEnterItsBayAndOthersKeepOut) {
  // The approaches dock to the car standing in IN1: they end inside the bay (the docked
  // robot reaches past the bay's 3 m width). A retrieve from A01 to OUT1 by the same pair
  // works at OUT1 only: its approaches keep out of IN1, its returns start in OUT1.
  const auto& L = demo();
  planner::Planner P(L);
  planner::ReservationTable table;
  const auto park = job(L, "A", planner::JobKind::Park, "A01", "IN1", L.pairs[0]);
  const auto pp = P.plan_job(park, table);
  expect_valid(P, park, pp, {});
  for (const auto& rp : pp.robots)
    EXPECT_GE(sweep::first_collision(sweep_bay(L, "IN1"), rp.approach, robot_fp(L)), 0) << rp.robot_id;
  P.park_car("A01", L.max_car);
  auto ret = job(L, "B", planner::JobKind::Retrieve, "A01", "OUT1", L.pairs[0]);
  ret.car = L.max_car;
  const auto pr = P.plan_job(ret, table);
  expect_valid(P, ret, pr, {"A01"});
  for (const auto& rp : pr.robots) {
    EXPECT_LT(sweep::first_collision(sweep_bay(L, "IN1"), rp.approach, robot_fp(L)), 0) << rp.robot_id;
    EXPECT_LT(sweep::first_collision(sweep_bay(L, "IN1"), rp.ret, robot_fp(L)), 0) << rp.robot_id;
    EXPECT_GE(sweep::first_collision(sweep_bay(L, "OUT1"), rp.ret, robot_fp(L)), 0) << rp.robot_id;
  }
}

TEST(PlanJob, AGoalReachableOnlyThroughABayIsNoPathNamingThePart) {
  // OUT1 moved and stretched across the whole garage west of the slots: a park from IN1
  // can reach its slot only through it, and says so rather than cross the bay.
  layout::Layout L = demo();
  for (auto& b : L.bays)
    if (b.id == "OUT1") {
      b.pose = {8.2, 8.9, M_PI / 2};
      b.length = 17.0;
      b.width = 1.5;
    }
  planner::Planner P(L);
  planner::ReservationTable table;
  const auto r = job(L, "A", planner::JobKind::Park, "A05", "IN1", L.pairs[0]);
  const auto plan = P.plan_job(r, table);
  EXPECT_EQ(plan.status, planner::Status::NoPath) << plan.message;
  EXPECT_EQ(plan.failed_part, planner::Part::Transport);
  EXPECT_NE(plan.message.find("keeping out of bay(s) OUT1"), std::string::npos) << plan.message;
  planner::PlannerOptions free_bays;
  free_bays.bays_for_cars = false;
  planner::Planner Q(L, free_bays);
  EXPECT_TRUE(Q.plan_job(r, table).found());  // the premise: through the bay it is plannable
}

TEST(PlanJob, IdleRobotsAreKeptClearByTheReservationMargin) {
  // An idle robot is a future start: its next job's first motion is checked against every
  // reservation with the table's margin (0.15 m). A plan passing it closer than that (the
  // static checks' 0.05 m allowed it) would block that job, or pass the robot that close as
  // it leaves. Here a robot stands beside R1's approach as planned without it, 0.10 m from
  // the path's footprints; planned with it, the job keeps 0.15 m.
  const auto& L = demo();
  planner::Planner P(L);
  planner::ReservationTable table;
  auto req = job(L, "j", planner::JobKind::Park, "A08", "IN1", L.pairs[0]);
  const auto blind = P.plan_job(req, table);
  ASSERT_TRUE(blind.found()) << blind.message;
  const auto& path = plan_of(blind, "R1").approach_path;
  // The longest piece of the path, and a robot beside its middle, parallel to it.
  std::size_t k = 1;
  for (std::size_t i = 1; i < path.size(); ++i)
    if (std::hypot(path[i].x - path[i - 1].x, path[i].y - path[i - 1].y) >
        std::hypot(path[k].x - path[k - 1].x, path[k].y - path[k - 1].y))
      k = i;
  const double dir = std::atan2(path[k].y - path[k - 1].y, path[k].x - path[k - 1].x);
  const Pose2 mid{(path[k].x + path[k - 1].x) / 2, (path[k].y + path[k - 1].y) / 2, dir};
  const auto& tr = plan_of(blind, "R1").approach;
  auto gap_at_least = [&](const Pose2& q, double gap) {
    const Box b = layout::inflated(layout::robot_box(L.robot, q), gap);
    for (const auto& s : tr.samples)
      if (layout::overlaps(b, layout::robot_box(L.robot, {s.x, s.y, s.theta}))) return false;
    return true;
  };
  std::optional<Pose2> idle;
  for (int side : {+1, -1}) {
    for (double d = 0.5; d < 3.0 && !idle; d += 0.01) {
      const Pose2 q = layout::compose(mid, {0, side * d, 0});
      if (gap_at_least(q, 0.10)) {
        if (P.footprint_free({layout::inflated(layout::robot_box(L.robot, q), 0.05)})) idle = q;
        break;
      }
    }
    if (idle) break;
  }
  ASSERT_TRUE(idle.has_value()) << "no free place beside the approach";
  ASSERT_FALSE(gap_at_least(*idle, 0.15));  // the blind plan passes it closer than the margin
  req.standing_robots = {*idle};
  const auto plan = P.plan_job(req, table);
  expect_valid(P, req, plan, {});
  // The idle robot as its next job will reserve it (standing from now on): no conflict.
  planner::ReservationTable next(table.check_dt(), table.margin());
  layout::Trajectory stand;
  stand.dt = 0.1;
  stand.samples.push_back({});
  stand.samples.back().x = idle->x;
  stand.samples.back().y = idle->y;
  stand.samples.back().theta = idle->theta;
  ASSERT_FALSE(next.commit({planner::Reservation{"next", "idle robot", stand, robot_fp(L), 0,
                                                 std::numeric_limits<double>::infinity()}})
                   .has_value());
  for (const auto& r : plan.reservations) EXPECT_FALSE(next.first_conflict(r).has_value()) << r.label;
}

TEST(PlanJob, LiftAndLowerAreInThePlansTiming) {
  // The transport starts lift_s after the later docking ends and the returns lower_s after
  // the transport's end; the reservations hold the robots docked and the assembly at the
  // drop-off meanwhile. 0 and 0 give the transport right after the docks, the returns right
  // after the transport.
  const auto& L = demo();
  for (const auto& [lift, lower] : {std::pair{0.0, 0.0}, std::pair{2.0, 4.0}}) {
    planner::PlannerOptions o;
    o.lift_s = lift;
    o.lower_s = lower;
    planner::Planner P(L, o);
    planner::ReservationTable table;
    const auto req = job(L, "j", planner::JobKind::Park, "A05", "IN1", L.pairs[0]);
    const auto plan = P.plan_job(req, table);
    expect_valid(P, req, plan, {});
    const double docked = std::max(plan.robots[0].approach.end_time(), plan.robots[1].approach.end_time());
    const double wait = [&] {
      for (const auto& s : plan.segments)
        if (s.part == planner::Part::Transport) return s.wait_s;
      return -1.0;
    }();
    EXPECT_NEAR(plan.transport.start_time(), docked + lift + wait, 1e-6) << lift;
    const double first_return = std::min(plan.robots[0].ret.start_time(), plan.robots[1].ret.start_time());
    EXPECT_GE(first_return, plan.transport.end_time() + lower - 1e-6) << lower;
    for (const auto& r : plan.reservations)
      if (r.label == "transport") {
        EXPECT_NEAR(r.hold_from, docked, 1e-6);
        EXPECT_NEAR(r.hold_until, plan.transport.end_time() + lower, 1e-6);
      }
  }
  planner::PlannerOptions bad;
  bad.lift_s = -1;
  EXPECT_THROW(planner::Planner(L, bad), std::invalid_argument);
}

TEST(PlanJob, BothRobotsDockTogetherTheFirstThereWaitsForItsPartner) {
  // The server sends the dock as one step, once both robots stand at their pre-dock poses:
  // the plan has both docks start together, the robot that gets there first waiting at its
  // pre-dock pose (or setting off later). Planned docking at once, such a robot stood 5 s
  // longer than its plan beside the entry bay, where another pair's approach then passed.
  const auto& L = demo();
  planner::Planner P(L);
  int waited = 0;
  for (const char* slot : {"A01", "A05", "A10", "B01", "B05", "B10"}) {
    for (const auto kind : {planner::JobKind::Park, planner::JobKind::Retrieve}) {
      SCOPED_TRACE(std::string(slot) + (kind == planner::JobKind::Park ? " park" : " retrieve"));
      if (kind == planner::JobKind::Retrieve) P.park_car(slot, L.max_car);
      planner::ReservationTable table;
      const auto req = job(L, "j", kind, slot, kind == planner::JobKind::Park ? "IN1" : "OUT1", L.pairs[0]);
      const auto plan = P.plan_job(req, table);
      expect_valid(P, req, plan, {});
      if (kind == planner::JobKind::Retrieve) P.remove_car(slot);
      if (!plan.found()) continue;
      double dock_t[2], arrive_t[2];
      for (int i = 0; i < 2; ++i) {
        const auto& a = plan.robots[static_cast<std::size_t>(i)].approach;
        const std::size_t k = planner::dock_start_index(a, L.robot.insertion);
        dock_t[i] = a.samples[k].t;
        // When it first reached its pre-dock pose.
        std::size_t first = k;
        while (first > 0 && std::hypot(a.samples[first - 1].x - a.samples[k].x, a.samples[first - 1].y - a.samples[k].y) < 1e-6)
          --first;
        arrive_t[i] = a.samples[first].t;
      }
      EXPECT_NEAR(dock_t[0], dock_t[1], plan.robots[0].approach.dt + 1e-6) << "both docks start together";
      if (std::abs(arrive_t[0] - arrive_t[1]) > 0.5) ++waited;
    }
  }
  EXPECT_GT(waited, 0) << "no case where one robot waited at its pre-dock pose";
  planner::PlannerOptions bad;
  bad.partner_time_clearance = -1;
  EXPECT_THROW(planner::Planner(L, bad), std::invalid_argument);
}
