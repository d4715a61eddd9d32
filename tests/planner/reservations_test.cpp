#include <gtest/gtest.h>

#include <limits>

#include "icart/planner/reservations.hpp"

using namespace icart;
using planner::Reservation;
using planner::ReservationTable;

namespace {
// Straight run along x from x0 at 1 m/s, sampled every 0.1 s.
layout::Trajectory run(double x0, double y, double t0, double seconds) {
  layout::Trajectory tr;
  tr.dt = 0.1;
  for (int k = 0; k <= static_cast<int>(seconds * 10 + 0.5); ++k) {
    layout::TrajectorySample s;
    s.t = t0 + 0.1 * k;
    s.x = x0 + 0.1 * k;
    s.y = y;
    s.vx = 1;
    tr.samples.push_back(s);
  }
  return tr;
}
const std::vector<layout::Box> kRobot{{{0, 0, 0}, 2.3, 1.0}};
}  // namespace

TEST(Reservations, CrossingAtTheSameTimeConflicts) {
  ReservationTable t;
  ASSERT_FALSE(t.commit({Reservation{"a", "a1", run(0, 0, 0, 10), kRobot, 0, 10}}).has_value());
  // Same line, same time, the other way: conflict.
  layout::Trajectory back = run(0, 0, 0, 10);
  for (auto& s : back.samples) s.x = 10 - (s.x - 0);
  const auto c = t.first_conflict(Reservation{"b", "b1", back, kRobot, 0, 10});
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(c->job_id, "a");
  EXPECT_NEAR(c->time, 3.5, 0.6);  // they meet where the 2.3 m bodies touch
  // Same place, later: no conflict.
  EXPECT_FALSE(t.first_conflict(Reservation{"b", "b1", layout::shifted(back, 20), kRobot, 20, 30}).has_value());
  // A parallel lane 1.4 m away: no conflict; 1.1 m away: within the margin.
  EXPECT_FALSE(t.first_conflict(Reservation{"b", "b1", run(0, 1.4, 0, 10), kRobot, 0, 10}).has_value());
  EXPECT_TRUE(t.first_conflict(Reservation{"b", "b1", run(0, 1.1, 0, 10), kRobot, 0, 10}).has_value());
}

TEST(Reservations, HoldsCountAndCommitIsAllOrNothing) {
  ReservationTable t;
  const double inf = std::numeric_limits<double>::infinity();
  // Robot parked at x = 20 for good after its run.
  ASSERT_FALSE(t.commit({Reservation{"a", "a1", run(10, 0, 0, 10), kRobot, 0, inf}}).has_value());
  // Passing x = 20 an hour later still conflicts with the hold.
  const auto later = Reservation{"b", "b1", run(15, 0, 3600, 10), kRobot, 3600, 3610};
  EXPECT_TRUE(t.first_conflict(later).has_value());
  // A job with one good and one conflicting reservation is refused as a whole.
  const auto good = Reservation{"b", "b0", run(0, 30, 0, 5), kRobot, 0, 5};
  EXPECT_TRUE(t.commit({good, later}).has_value());
  EXPECT_EQ(t.entries().size(), 1u);
  EXPECT_EQ(t.release("a"), 1u);
  EXPECT_FALSE(t.commit({good, later}).has_value());
  EXPECT_EQ(t.entries().size(), 2u);
  EXPECT_EQ(t.release("nobody"), 0u);
}

TEST(Reservations, StandingBeforeTheStartCounts) {
  ReservationTable t;
  // b waits at x = 5 from t = 0 and leaves at t = 50; a drives through x = 5 at t ~ 5.
  ASSERT_FALSE(t.commit({Reservation{"a", "a1", run(0, 0, 0, 10), kRobot, 0, 10}}).has_value());
  layout::Trajectory b = run(5, 0, 50, 5);
  EXPECT_TRUE(t.first_conflict(Reservation{"b", "b1", b, kRobot, 0, 55}).has_value());
  EXPECT_FALSE(t.first_conflict(Reservation{"b", "b1", b, kRobot, 50, 55}).has_value());
}
