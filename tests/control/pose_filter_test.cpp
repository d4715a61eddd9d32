// The localisation filter: odometry with a 1 % drift fused with 10 Hz fixes
// of 1 cm and 0.2 degrees (the simulator's defaults, a lidar localiser's
// class) gives the pose the garage's placement target needs; late fixes are
// met with the odometry of their instant; an outlier is ignored.
#include "icart/control/pose_filter.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

using namespace icart::control;

namespace {

constexpr double kDt = 1e-3;
constexpr double kFixRate = 10.0;
constexpr double kFixNoiseM = 0.01;
constexpr double kFixNoiseRad = 0.2 * 3.14159265358979323846 / 180.0;
constexpr double kOdometryBias = 0.01;  // the wheels read 1 % long

/// A robot driving a straight line at `speed` for `drive_s`, then at rest
/// for `rest_s`; its odometry reads every motion kOdometryBias long and
/// turns 0.5 mrad per metre (a heading drift); fixes measured every
/// 1 / kFixRate and delivered `latency_s` later. The filter's correction is
/// applied each time (as the agent does when the robot may move).
struct DriveRun {
  double speed = 1.0, drive_s = 20.0, rest_s = 5.0, latency_s = 0.0;
  double max_moving_error_m = 0.0;  ///< over the last half of the drive
  double final_error_m = 0.0, final_error_rad = 0.0;
  double dead_reckoning_error_m = 0.0;

  void run(std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0.0, 1.0);
    PoseFilter f;
    Vec3 truth = Vec3::Zero(), odometry = Vec3::Zero(), raw = Vec3::Zero();
    f.reset(0.0, odometry);
    struct Pending { double measured, due; Vec3 fix; };
    std::vector<Pending> queue;
    const long ticks = std::lround((drive_s + rest_s) / kDt);
    long next_fix = 0;
    for (long k = 1; k <= ticks; ++k) {
      const double t = k * kDt;
      const double v = t <= drive_s ? speed : 0.0;
      const Vec3 step(v * kDt, 0.0, 0.0);
      truth += step;
      const Vec3 sensed((1.0 + kOdometryBias) * step.x(), 0.0, 5e-4 * step.x());
      const auto advance = [&](const Vec3& p) {  // sensed body motion on a pose
        return Vec3(p.x() + std::cos(p.z()) * sensed.x(), p.y() + std::sin(p.z()) * sensed.x(), p.z() + sensed.z());
      };
      odometry = advance(odometry);
      raw = advance(raw);
      f.record(t, odometry);
      if (k >= next_fix) {
        next_fix += std::lround(1.0 / kFixRate / kDt);
        queue.push_back({t, t + latency_s,
                         Vec3(truth.x() + kFixNoiseM * n(rng), truth.y() + kFixNoiseM * n(rng), kFixNoiseRad * n(rng))});
      }
      while (!queue.empty() && queue.front().due <= t + 1e-12) {
        if (f.fuse(queue.front().measured, queue.front().fix)) {
          odometry = f.pending().apply(odometry);
          f.applied();
        }
        queue.erase(queue.begin());
      }
      if (t > drive_s / 2 && t <= drive_s)
        max_moving_error_m = std::max(max_moving_error_m, std::hypot(odometry.x() - truth.x(), odometry.y() - truth.y()));
    }
    final_error_m = std::hypot(odometry.x() - truth.x(), odometry.y() - truth.y());
    final_error_rad = std::abs(wrapAngle(odometry.z() - truth.z()));
    dead_reckoning_error_m = std::hypot(raw.x() - truth.x(), raw.y() - truth.y());
  }
};

// The garage's placement target: 1 cm and 0.3 degrees for every car, a
// median of 5 mm. A car is set down where its leader believes it is after a
// transport and a rest (the leader settles 1 s, then the lower, then its
// return): the estimate at rest must be within half the 1 cm target, so
// that the rest of the budget is the controller's.
constexpr double kAtRestM = 0.005;
constexpr double kAtRestRad = 0.3 * 3.14159265358979323846 / 180.0 / 2.0;
// While driving, the error is the lag of a filter that has no bias state,
// d (1 - K) / K, plus its noise. d = 1 mm of drift per fix interval at
// 1 m/s, R = (1 cm)^2; the steady gain solves K^2 R + K d^2 = d^2, K = 0.1:
// a lag of 9 mm, and a noise of sqrt(d^2 (1 - K) / K) = 3 mm, 9 mm at the
// 3 sigma a 10 s maximum reaches: 18 mm. (A latency-blind filter would be
// pulled back by the 10 cm driven in a 0.1 s latency.)
constexpr double kMovingM = 0.02;

}  // namespace

TEST(PoseFilter, DriftIsRemovedAtRestAfterATransportsDrive) {
  for (std::uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
    DriveRun r;
    r.run(seed);
    SCOPED_TRACE(seed);
    EXPECT_GT(r.dead_reckoning_error_m, 0.19);  // 1 % of 20 m: what it corrects
    EXPECT_LT(r.final_error_m, kAtRestM);
    EXPECT_LT(r.final_error_rad, kAtRestRad);
    EXPECT_LT(r.max_moving_error_m, kMovingM);
  }
}

TEST(PoseFilter, ALateFixIsComparedWithTheOdometryOfItsInstant) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    DriveRun r;
    r.latency_s = 0.1;
    r.run(seed);
    SCOPED_TRACE(seed);
    EXPECT_LT(r.final_error_m, kAtRestM);
    EXPECT_LT(r.max_moving_error_m, kMovingM);
  }
}

TEST(PoseFilter, AnOutlierIsIgnoredAndCounted) {
  PoseFilter f;
  f.reset(0.0, Vec3(1.0, 2.0, 0.0));
  for (int k = 1; k <= 100; ++k) f.record(k * kDt, Vec3(1.0, 2.0, 0.0));
  EXPECT_FALSE(f.fuse(0.05, Vec3(2.0, 2.0, 0.0)));  // a metre off: a reflection, not the robot
  EXPECT_TRUE(f.pending().identity());
  EXPECT_EQ(f.fixes_ignored(), 1u);
  EXPECT_TRUE(f.fuse(0.05, Vec3(1.004, 2.0, 0.0)));
  EXPECT_GT(f.pending().offset.x(), 0.0);
  EXPECT_LT(f.pending().offset.x(), 0.004);  // moved part of the way: the start pose is trusted too
  EXPECT_EQ(f.fixes_used(), 1u);
}

TEST(PoseFilter, AFixOlderThanTheHistoryIsIgnored) {
  PoseFilter f;
  f.reset(10.0, Vec3::Zero());
  EXPECT_FALSE(f.fuse(9.0, Vec3::Zero()));
  EXPECT_EQ(f.fixes_ignored(), 1u);
}

TEST(PoseFilter, APendingCorrectionTurnsAboutTheEstimate) {
  PoseCorrection c;
  c.angle = 0.1;
  c.offset = Vec2(0.5, 0.0);
  const Vec3 p = c.apply(Vec3(1.0, 0.0, 0.2));
  EXPECT_NEAR(p.x(), 0.5 + std::cos(0.1), 1e-12);
  EXPECT_NEAR(p.y(), std::sin(0.1), 1e-12);
  EXPECT_NEAR(p.z(), 0.3, 1e-12);
}

TEST(PoseFilter, ACorrectionTakenInPartsEndsWhereTheWholeOneWould) {
  PoseFilter f;
  f.reset(0.0, Vec3(3.0, 1.0, 0.4));
  for (int k = 1; k <= 10; ++k) f.record(k * kDt, Vec3(3.0, 1.0, 0.4));
  ASSERT_TRUE(f.fuse(0.005, Vec3(3.02, 0.99, 0.405)));
  Vec3 whole = f.pending().apply(Vec3(3.0, 1.0, 0.4));
  Vec3 odometry(3.0, 1.0, 0.4);
  for (int k = 0; k < 200; ++k) odometry = f.take(0.05, odometry).apply(odometry);
  odometry = f.take(1.0, odometry).apply(odometry);
  EXPECT_NEAR(odometry.x(), whole.x(), 1e-12);
  EXPECT_NEAR(odometry.y(), whole.y(), 1e-12);
  EXPECT_NEAR(odometry.z(), whole.z(), 1e-12);
  EXPECT_TRUE(f.pending().identity() || std::abs(f.pending().angle) < 1e-15);
}
