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
// Straight run along y at x from y0 at 1 m/s, sampled every 0.1 s (heading along x, as run's).
layout::Trajectory run_y(double x, double y0, double t0, double seconds) {
  layout::Trajectory tr = run(0, 0, t0, seconds);
  for (auto& s : tr.samples) {
    s.y = y0 + s.x;
    s.x = x;
    s.vx = 0;
    s.vy = 1;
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

TEST(Reservations, TimeClearanceFindsWhatAShiftedMotionWouldHit) {
  ReservationTable t;
  // a drives along y = 0 from x = 0 to 10 during [0, 10] and then leaves the table.
  ASSERT_FALSE(t.commit({Reservation{"a", "a1", run(0, 0, 0, 10), kRobot, 0, 10}}).has_value());
  // b crosses a's lane at x = 5 going north (1 m/s, along y from -5 to 5, starting at t0).
  // The bodies (one grown by 0.15 m) overlap there while a is in t (3.2, 6.8) and b in
  // (t0 + 3.2, t0 + 6.8). From t0 = 6 on, b comes 2.4 s after a: clear with 2 s of slack.
  auto north = [](double t0) {
    layout::Trajectory tr = run_y(5, -5, t0, 10);
    for (auto& s : tr.samples) s.theta = M_PI / 2;
    return tr;
  };
  auto b = [&](double t0) { return Reservation{"b", "b1", north(t0), kRobot, t0, t0 + 10}; };
  EXPECT_FALSE(t.first_conflict(b(6.0)).has_value());
  EXPECT_FALSE(t.first_conflict(b(6.0), "", 2.0).has_value());
  EXPECT_TRUE(t.first_conflict(b(1.0)).has_value());
  // 0.7 s behind a: clear at the same instant, but a 1 s late (or b 1 s early) meets it.
  const double t_close = 4.3;
  EXPECT_FALSE(t.first_conflict(b(t_close)).has_value());
  const auto c = t.first_conflict(b(t_close), "", 2.0);
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(c->job_id, "a");
  EXPECT_FALSE(c->permanent);
  // That is the conflict with a moved 1 s later, which the plain check finds too.
  ReservationTable late;
  auto a_late = Reservation{"a", "a1", layout::shifted(run(0, 0, 0, 10), 1.0), kRobot, 0, 11};
  ASSERT_FALSE(late.commit({a_late}).has_value());
  EXPECT_TRUE(late.first_conflict(b(t_close)).has_value());
  // a's finite hold counts up to the clearance after it: b leaving from a's last pose
  // (x = 10) 1.5 s after a's hold ends conflicts with 2 s of slack, not with 1 s.
  ReservationTable h;
  ASSERT_FALSE(h.commit({Reservation{"a", "a1", run(0, 0, 0, 10), kRobot, 0, 12}}).has_value());
  const layout::Trajectory away = run_y(10, 0, 13.5, 5);
  EXPECT_FALSE(h.first_conflict(Reservation{"b", "b1", away, kRobot, 13.5, 20}).has_value());
  EXPECT_TRUE(h.first_conflict(Reservation{"b", "b1", away, kRobot, 13.5, 20}, "", 2.0).has_value());
  EXPECT_FALSE(h.first_conflict(Reservation{"b", "b1", away, kRobot, 13.5, 20}, "", 1.0).has_value());
  // Bad clearances are misuse.
  EXPECT_THROW((void)t.first_conflict(b(3.0), "", -1.0), std::invalid_argument);
  EXPECT_THROW((void)t.first_conflict(b(3.0), "", std::numeric_limits<double>::infinity()), std::invalid_argument);
}

TEST(Reservations, WaitingAtTheStartIsCheckedAtTheSameInstantAndCannotBeWaitedOut) {
  ReservationTable t;
  // a drives along y = 0 through x = 5 at t = 5 (the 2.3 m bodies, one grown by 0.15 m,
  // overlap while |x_a - 5| < 2.45, i.e. t in (2.55, 7.45)).
  ASSERT_FALSE(t.commit({Reservation{"a", "a1", run(0, 0, 0, 10), kRobot, 0, 10}}).has_value());
  // b stands on a's lane at x = 5 from hold_from and leaves northwards at t = 50.
  const layout::Trajectory b = run_y(5, 0, 50, 5);
  // Standing there from t = 8: clear, even with 2 s of slack. Its wait is checked at the
  // same instant only: b stands there anyway, a's timing does not change that.
  EXPECT_FALSE(t.first_conflict(Reservation{"b", "b1", b, kRobot, 8.0, 55}, "", 2.0).has_value());
  // From t = 4: it stands where a is passing, which no later start of b can resolve.
  const auto c = t.first_conflict(Reservation{"b", "b1", b, kRobot, 4.0, 55}, "", 2.0);
  ASSERT_TRUE(c.has_value());
  EXPECT_TRUE(c->permanent);
  EXPECT_NEAR(c->time, 4.0, 1e-9);
  // Once it moves the slack applies: leaving a's last pose (x = 10, held until 10) at 11
  // conflicts with a 2 s late, not at the same instant.
  const layout::Trajectory off = run_y(10, 0, 11, 5);
  EXPECT_FALSE(t.first_conflict(Reservation{"b", "b1", off, kRobot, 11, 16}).has_value());
  EXPECT_TRUE(t.first_conflict(Reservation{"b", "b1", off, kRobot, 11, 16}, "", 2.0).has_value());
}

TEST(Reservations, MeetingAPlaceHeldForGoodCannotBeWaitedOut) {
  ReservationTable t;
  // a drives along y = 0 from x = 0 to 10 during [0, 10] and stays at x = 10 for good.
  ASSERT_FALSE(t.commit({Reservation{"a", "a1", run(0, 0, 0, 10), kRobot, 0, std::numeric_limits<double>::infinity()}})
                   .has_value());
  // b crosses x = 10 going north from t = 30, long after a has stopped there: no delay of b
  // helps, a is still there, so the wait search may stop at once (and detour).
  layout::Trajectory b = run_y(10, -5, 30, 10);
  const auto c = t.first_conflict(Reservation{"b", "b1", b, kRobot, 30, 40}, "", 2.0);
  ASSERT_TRUE(c.has_value());
  EXPECT_TRUE(c->permanent);
  EXPECT_GT(c->time, 30.0);
  // Crossing x = 5 instead, b leaving at t = 1 meets a passing there, which a later start
  // of b avoids.
  const auto m = t.first_conflict(Reservation{"b", "b1", run_y(5, -5, 1, 10), kRobot, 1, 11}, "", 2.0);
  ASSERT_TRUE(m.has_value());
  EXPECT_FALSE(m->permanent);
}
