// The production planner adapter (make_planner_adapter) through the server's
// JobPlanner port, in process on the demo garage: how it re-times a late
// job's reservations.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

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
    srv::PlanInput in;
    in.job_id = id;
    in.kind = icart::api::JobKind::park;
    in.slot_id = slot;
    in.bay_id = "IN1";
    in.leader_id = leader;
    in.follower_id = follower;
    in.car = {4.6, 1.85};
    in.car_pickup = pose(layout_.find_bay("IN1")->pose);
    in.car_dropoff = pose(layout_.find_slot(slot)->pose);
    in.leader_start = in.leader_home = home(lh);
    in.follower_start = in.follower_home = home(fh);
    in.start_time_s = 0;
    in.time_limit_s = 20;
    return planner_->plan(in);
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

// A job the adapter has no plan of cannot be re-timed: unsupported, not blocked.
TEST_F(Adapter, AJobWithoutAPlanIsNotReTimed) {
  EXPECT_EQ(planner_->retime(42, 0.0, 3.0).status, srv::Retimed::Status::unsupported);
}

}  // namespace
