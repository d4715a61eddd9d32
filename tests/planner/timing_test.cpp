// The blended time law: limits, continuity, rest at the ends and at stops, corners cut
// only inside their blend windows.
#include <gtest/gtest.h>

#include <cmath>

#include "path.hpp"

using namespace icart::planner::detail;
using icart::layout::Pose2;

namespace {
const Limits kLim{1.0, 0.5, 0.6, 0.4};
const std::vector<Pose2> kL{{0, 0, 0}, {10, 0, 0}, {10, 8, 1.2}, {2, 9, 1.2}};
}  // namespace

TEST(TimedPath, WithinLimitsContinuousAndAtRestAtTheEnds) {
  const TimedPath tp(kL, {}, kLim);
  ASSERT_GT(tp.duration(), 0);
  icart::layout::TrajectorySample prev, s;
  tp.eval(0, prev);
  EXPECT_EQ(prev.vx, 0);
  EXPECT_EQ(prev.ax, 0);
  EXPECT_NEAR(prev.x, 0, 1e-12);
  const double h = 1e-3;
  for (double t = h; t <= tp.duration(); t += h) {
    tp.eval(t, s);
    EXPECT_LE(std::hypot(s.vx, s.vy), kLim.v + 1e-9);
    EXPECT_LE(std::abs(s.omega), kLim.w + 1e-9);
    EXPECT_LE(std::hypot(s.ax, s.ay), kLim.a + 1e-9);
    EXPECT_LE(std::abs(s.alpha), kLim.alpha + 1e-9);
    // Continuity of position, velocity and acceleration (no jumps at phase boundaries).
    EXPECT_LT(std::hypot(s.x - prev.x, s.y - prev.y), kLim.v * h + 1e-6);
    EXPECT_LT(std::hypot(s.vx - prev.vx, s.vy - prev.vy), kLim.a * h + 1e-6);
    EXPECT_LT(std::hypot(s.ax - prev.ax, s.ay - prev.ay), 0.01);
    prev = s;
  }
  tp.eval(tp.duration(), s);
  EXPECT_NEAR(s.x, 2, 1e-9);
  EXPECT_NEAR(s.y, 9, 1e-9);
  EXPECT_NEAR(s.theta, 1.2, 1e-9);
  EXPECT_NEAR(std::hypot(s.vx, s.vy), 0, 1e-9);
  EXPECT_NEAR(std::hypot(s.ax, s.ay), 0, 1e-9);
  EXPECT_EQ(tp.corner_blends().size(), 2u);
}

TEST(TimedPath, LeavesThePolylineOnlyInsideBlendWindows) {
  const TimedPath tp(kL, {}, kLim);
  icart::layout::TrajectorySample s;
  for (double t = 0; t <= tp.duration(); t += 0.01) {
    tp.eval(t, s);
    bool in_blend = false;
    for (const auto& b : tp.corner_blends()) in_blend = in_blend || (t >= b.t0 - 1e-9 && t <= b.t1 + 1e-9);
    if (in_blend) continue;
    // Distance to the polyline.
    double d = 1e9;
    for (std::size_t i = 1; i < kL.size(); ++i) {
      const double ax = kL[i - 1].x, ay = kL[i - 1].y, bx = kL[i].x, by = kL[i].y;
      const double u = std::clamp(((s.x - ax) * (bx - ax) + (s.y - ay) * (by - ay)) / ((bx - ax) * (bx - ax) + (by - ay) * (by - ay)), 0.0, 1.0);
      d = std::min(d, std::hypot(s.x - ax - u * (bx - ax), s.y - ay - u * (by - ay)));
    }
    EXPECT_LT(d, 1e-9) << "t=" << t;
  }
}

TEST(TimedPath, StopsAreAtRestAndSlower) {
  const TimedPath blended(kL, {}, kLim);
  const TimedPath stopped(kL, {false, true, true, false}, kLim);
  EXPECT_TRUE(stopped.corner_blends().empty());
  EXPECT_GT(stopped.duration(), blended.duration());
  // At rest when passing (10, 0).
  icart::layout::TrajectorySample s;
  double best = 1e9, vel = 1e9;
  for (double t = 0; t <= stopped.duration(); t += 0.001) {
    stopped.eval(t, s);
    const double d = std::hypot(s.x - 10, s.y);
    if (d < best) {
      best = d;
      vel = std::hypot(s.vx, s.vy);
    }
  }
  EXPECT_LT(best, 1e-6);
  EXPECT_LT(vel, 1e-3);
  // Sampled trajectories end on the last pose at rest.
  const auto tr = stopped.sampled(100, 0.1);
  EXPECT_DOUBLE_EQ(tr.start_time(), 100);
  EXPECT_NEAR(tr.samples.back().x, 2, 1e-9);
  EXPECT_EQ(tr.samples.back().vx, 0);
}

TEST(TimedPath, ShortPiecesSlowDownToFitTheirBlends) {
  const std::vector<Pose2> zig{{0, 0, 0}, {0.3, 0, 0}, {0.3, 0.3, 0}, {0.6, 0.3, 0}, {0.6, 0.6, 0}};
  const TimedPath tp(zig, {}, kLim);
  icart::layout::TrajectorySample s;
  for (double t = 0; t <= tp.duration(); t += 0.002) {
    tp.eval(t, s);
    EXPECT_LE(std::hypot(s.ax, s.ay), kLim.a + 1e-9);
  }
  tp.eval(tp.duration(), s);
  EXPECT_NEAR(s.x, 0.6, 1e-9);
  EXPECT_NEAR(s.y, 0.6, 1e-9);
}
