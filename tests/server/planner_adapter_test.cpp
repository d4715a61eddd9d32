// The production planner adapter (make_planner_adapter) through the server's
// JobPlanner port, in process on the demo garage: how it re-times a late
// job's reservations.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>

#include "harness.hpp"
#include "icart/layout/layout.hpp"
#include "icart/server/server.hpp"

namespace {
namespace srv = icart::server;

class Adapter : public ::testing::Test {
 protected:
  Adapter() : layout_(icart::layout::load_layout(icart::test::demo_garage())), planner_(srv::make_planner_adapter(layout_)) {}

  icart::api::Pose2 pose(const icart::layout::Pose2& p) const { return {p.x, p.y, p.theta}; }
  icart::api::Pose2 home(const char* id) const { return pose(layout_.find_home(id)->pose); }

  /// A park of a 4.6 m car from IN1 into `slot` by `leader` / `follower`, who
  /// start at (and go back to) the homes named.
  srv::PlanOutput park(std::int64_t id, const char* slot, const char* leader, const char* lh, const char* follower,
                       const char* fh) {
    srv::PlanInput in = job(id, icart::api::JobKind::park, slot, "IN1", leader, follower, {4.6, 1.85});
    in.leader_start = in.leader_home = home(lh);
    in.follower_start = in.follower_home = home(fh);
    return planner_->plan(in);
  }

  /// A job of `kind` between `slot` and `bay` (the car picked up at the bay
  /// for a park, at the slot for a retrieve), from t = 0; its robots' starts
  /// and homes are the caller's to set.
  srv::PlanInput job(std::int64_t id, icart::api::JobKind kind, const char* slot, const char* bay, const char* leader,
                     const char* follower, icart::api::CarDims car) const {
    srv::PlanInput in;
    in.job_id = id;
    in.kind = kind;
    in.slot_id = slot;
    in.bay_id = bay;
    in.leader_id = leader;
    in.follower_id = follower;
    in.car = car;
    const auto at_slot = pose(layout_.find_slot(slot)->pose), at_bay = pose(layout_.find_bay(bay)->pose);
    const bool parks = kind == icart::api::JobKind::park;
    in.car_pickup = parks ? at_bay : at_slot;
    in.car_dropoff = parks ? at_slot : at_bay;
    in.start_time_s = 0;
    in.time_limit_s = 20;
    return in;
  }

  icart::layout::Layout layout_;
  std::unique_ptr<srv::JobPlanner> planner_;
};

double first_t(const std::vector<icart::api::robot::Sample>& a, const std::vector<icart::api::robot::Sample>& b) {
  return std::min(a.front().t, b.front().t);
}

// A job late at its return (its car lowered in the slot) has only what is
// still ahead of it moved: its robots, docked in the entry bay until its
// transport left, are not put back there. Re-timed by 100 s at its return,
// job 1 must not keep a second job's pair out of IN1 until 100 s after job 1
// left it (as when its robots' docked standing was moved along with the rest).
TEST_F(Adapter, AJobReTimedAtItsReturnDoesNotStandAgainWhereItStoodBefore) {
  const auto a = park(1, "A01", "R1", "H1", "R2", "H2");
  ASSERT_EQ(a.status, srv::PlanOutput::Status::ok) << a.reason;
  const double transport = a.transport.front().t;
  const double ret = first_t(a.leader_return, a.follower_return);
  const double delay = 100;
  const auto r = planner_->retime(1, ret, delay);
  ASSERT_EQ(r.status, srv::Retimed::Status::retimed) << r.reason;
  EXPECT_NEAR(r.delay_s, delay, 5.0) << "waits more than the delay it was asked for";

  const auto b = park(2, "A02", "R3", "H3", "R4", "H4");
  ASSERT_EQ(b.status, srv::PlanOutput::Status::ok) << b.reason;
  const double b_docked = std::max(b.leader_dock.back().t, b.follower_dock.back().t);
  std::cout << "job 1: transport from t=" << transport << " s, return re-timed from t=" << ret << " s by "
            << r.delay_s << " s; job 2 docked in IN1 at t=" << b_docked << " s\n";
  EXPECT_LT(b_docked, transport + delay) << "job 2 waited for job 1's robots to leave IN1 a second time";
}

// A late step whose every delay meets another job is answered blocked, with
// the reservation in the way, and changes nothing: re-timed again later, once
// the way is clear, it is.
TEST_F(Adapter, AReTimingWithNoClearDelayIsBlockedAndSaysWhatIsInTheWay) {
  const auto a = park(1, "A01", "R1", "H1", "R2", "H2");
  ASSERT_EQ(a.status, srv::PlanOutput::Status::ok) << a.reason;
  // Job 2's pair comes to IN1 for the next car as soon as job 1 has left it.
  const auto b = park(2, "A02", "R3", "H3", "R4", "H4");
  ASSERT_EQ(b.status, srv::PlanOutput::Status::ok) << b.reason;
  const double b_docked = std::max(b.leader_dock.back().t, b.follower_dock.back().t);
  // Job 1 still in IN1 (its transport not started) when job 2 docks there,
  // and job 2 then holds IN1 until its own transport, for good after that
  // as far as a delay of job 1 up to 120 s more can tell: no delay is clear.
  const double transport = a.transport.front().t;
  const auto r = planner_->retime(1, transport, b_docked - transport + 1.0);
  ASSERT_EQ(r.status, srv::Retimed::Status::blocked) << "delay " << r.delay_s << " s";
  std::cout << r.reason << "\n";
  EXPECT_NE(r.reason.find("job 2"), std::string::npos) << r.reason;
  // Nothing changed: job 1 re-timed by nothing is still clear.
  const auto again = planner_->retime(1, transport, 0.0);
  EXPECT_EQ(again.status, srv::Retimed::Status::retimed) << again.reason;
}

// What a re-timing covers before now (from_s + delay_s) is history. Job 1,
// late in IN1, re-timed once job 2 has come to IN1 and left it again: its
// robots' standing, extended over the time job 2 was there, used to meet
// job 2 "whatever the delay" (a 3-pair run held a transport 54 s, until the
// other job ended). Now only what lies ahead is checked.
TEST_F(Adapter, AReTimingIsNotBlockedByAConflictThatIsPast) {
  const auto a = park(1, "A01", "R1", "H1", "R2", "H2");
  ASSERT_EQ(a.status, srv::PlanOutput::Status::ok) << a.reason;
  const auto b = park(2, "A02", "R3", "H3", "R4", "H4");
  ASSERT_EQ(b.status, srv::PlanOutput::Status::ok) << b.reason;
  const double transport = a.transport.front().t, b_gone = b.transport.back().t;
  const auto r = planner_->retime(1, transport, b_gone - transport + 1.0);
  EXPECT_EQ(r.status, srv::Retimed::Status::retimed) << r.reason;
}

// A held step's robots stand where they are until a re-timing is clear, and
// plans made meanwhile must keep clear of them. Job 1 waits in IN1 for its
// transport; job 2 (a retrieve) ends with a robot at rest for good in the
// aisle in front of A01, so no delay of job 1 is clear (blocked). Its
// robots and car are then reserved in IN1 for good: job 3, a park from IN1
// planned meanwhile, cannot have IN1 (before, job 1's reservations there
// ended at its old transport time, and job 3 was planned to dock where
// job 1's robots stood: a 3-pair run's robot-robot contact).
TEST_F(Adapter, AHeldJobsRobotsAreReservedWhereTheyStandSoOtherPlansKeepClear) {
  const auto a = park(1, "A01", "R1", "H1", "R2", "H2");
  ASSERT_EQ(a.status, srv::PlanOutput::Status::ok) << a.reason;
  planner_->set_parked("A08", icart::api::CarDims{4.5, 1.8});
  srv::PlanInput in = job(2, icart::api::JobKind::retrieve, "A08", "OUT1", "R3", "R4", {4.5, 1.8});
  in.leader_start = home("H3");
  in.leader_home = {11.7, 8.9, M_PI / 2};  // in front of A01, for good
  in.follower_start = in.follower_home = home("H4");
  const auto b = planner_->plan(in);
  ASSERT_EQ(b.status, srv::PlanOutput::Status::ok) << b.reason;
  const double transport = a.transport.front().t, b_home = b.leader_return.back().t;
  const double delay = b_home - transport + 1.0, now = transport + delay;
  const auto r = planner_->retime(1, transport, delay);
  ASSERT_EQ(r.status, srv::Retimed::Status::blocked) << "delay " << r.delay_s << " s";
  std::cout << r.reason << "\n";
  EXPECT_NE(r.reason.find("reserved where they stand"), std::string::npos) << r.reason;
  planner_->release(2);  // job 2 done: its robots take job 3
  // Job 3 wants IN1 now: taken while job 1 stands there.
  srv::PlanInput c = job(3, icart::api::JobKind::park, "A03", "IN1", "R3", "R4", {4.6, 1.85});
  c.leader_start = c.leader_home = in.leader_home;
  c.follower_start = c.follower_home = home("H4");
  c.start_time_s = now;
  const auto p = planner_->plan(c);
  EXPECT_NE(p.status, srv::PlanOutput::Status::ok) << "job 3 docks in IN1 at t="
                                                    << (p.leader_dock.empty() ? 0.0 : p.leader_dock.back().t);
  // Once job 1 is done with (released), IN1 is free for job 3.
  planner_->release(1);
  const auto q = planner_->plan(c);
  EXPECT_EQ(q.status, srv::PlanOutput::Status::ok) << q.reason;
}

// A job the adapter has no plan of cannot be re-timed: unsupported, not blocked.
TEST_F(Adapter, AJobWithoutAPlanIsNotReTimed) {
  EXPECT_EQ(planner_->retime(42, 0.0, 3.0).status, srv::Retimed::Status::unsupported);
}

}  // namespace
