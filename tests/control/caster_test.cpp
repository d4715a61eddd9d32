#include "icart/control/caster.hpp"
#include "icart/control/controllers.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

using namespace icart::control;

TEST(CasterKinematics, TwistRoundTripsOnceTheCastersHaveTurned) {
  const CasterKinematics kin(CasterGeometry{});
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 1000; ++i) {
    const Vec3 t(u(rng), u(rng), u(rng));
    const CasterState turning = kin.inverse(t, {u(rng) * 3.0, u(rng) * 3.0});
    const CasterState c = kin.inverse(t, turning.steer);  // the casters are where they were sent
    EXPECT_EQ(c.steer, turning.steer);
    EXPECT_LT((kin.forward(c) - t).norm(), 1e-12) << t.transpose();
  }
}

TEST(CasterKinematics, NoCasterTurnsMoreThanAQuarterTurnPlusTheMargin) {
  const CasterKinematics kin(CasterGeometry{});
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 1000; ++i) {
    const std::array<double, 2> cur{u(rng) * 3.1, u(rng) * 3.1};
    const CasterState c = kin.inverse(Vec3(u(rng), u(rng), u(rng)), cur);
    for (std::size_t j = 0; j < 2; ++j)
      EXPECT_LE(std::abs(wrapAngle(c.steer[j] - cur[j])), M_PI / 2 + CasterKinematics::kFlipMargin + 1e-12);
  }
}

TEST(CasterKinematics, SidewaysMotionSteersBothCastersTo90Degrees) {
  const CasterKinematics kin(CasterGeometry{});
  const CasterState c = kin.inverse(Vec3(0.0, 0.5, 0.0), {1.0, 1.0});
  EXPECT_NEAR(c.steer[0], M_PI / 2, 1e-12);
  EXPECT_NEAR(c.steer[1], M_PI / 2, 1e-12);
  // Still turning: the wheel drives 0.5 m/s times cos^2 of the steering error (0.1 m wheel).
  EXPECT_NEAR(c.wheel_rate[0], 5.0 * std::pow(std::cos(M_PI / 2 - 1.0), 2), 1e-12);
  const CasterState turned = kin.inverse(Vec3(0.0, 0.5, 0.0), c.steer);
  EXPECT_NEAR(turned.wheel_rate[0], 5.0, 1e-12);
}

TEST(CasterKinematics, ACasterAtRightAnglesToItsVelocityTurnsOneWay) {
  // Docked sideways (casters along body y), then sent forward along body x:
  // the caster must keep turning the same way from one period to the next,
  // even with the velocity's direction jittering about 90 degrees off.
  const CasterKinematics kin(CasterGeometry{});
  std::array<double, 2> cur{M_PI / 2, M_PI / 2};
  const double max_step = 3.0 * 1e-3;  // 3 rad/s steering at 1 kHz
  for (int k = 0; k < 1000; ++k) {
    const double jitter = (k % 2 ? 1e-6 : -1e-6);
    const CasterState c = kin.inverse(Vec3(0.2, jitter, 0.0), cur);
    for (std::size_t j = 0; j < 2; ++j)
      cur[j] += std::clamp(wrapAngle(c.steer[j] - cur[j]), -max_step, max_step);
  }
  for (std::size_t j = 0; j < 2; ++j) EXPECT_LT(std::abs(wrapAngle(cur[j])), 1e-5) << cur[j];
}

TEST(CasterKinematics, NearZeroVelocityKeepsTheSteeringAngle) {
  const CasterKinematics kin(CasterGeometry{});
  const CasterState c = kin.inverse(Vec3(1e-5, -1e-5, 0.0), {0.4, -0.2});
  EXPECT_DOUBLE_EQ(c.steer[0], 0.4);
  EXPECT_DOUBLE_EQ(c.steer[1], -0.2);
}

TEST(CasterKinematics, OdometryIntegratesAStraightLineExactly) {
  Vec3 p(1.0, 2.0, M_PI / 2);
  for (int k = 0; k < 1000; ++k) p = integrateTwist(p, Vec3(0.5, 0.0, 0.0), 1e-3);
  EXPECT_NEAR(p.x(), 1.0, 1e-12);
  EXPECT_NEAR(p.y(), 2.5, 1e-12);
}

TEST(BaseTracker, FollowsATargetThatIsAlreadyReached) {
  const BaseTracker tr(BaseTrackerParams{});
  const Vec3 anchor(0.0, 0.8, 0.0);
  ControlTarget t{Vec3(0, 0, 0), Vec3(0, 0.1, 0)};
  const Vec3 base = compose(t.pose, anchor);
  const Vec3 cmd = tr.bodyTwist(t, anchor, base);
  EXPECT_LT((cmd - Vec3(0, 0.1, 0)).norm(), 1e-12);
  // Rotation about the car centre moves the base sideways.
  t.rate = Vec3(0, 0, 0.1);
  const Vec3 rot = tr.bodyTwist(t, anchor, base);
  EXPECT_NEAR(rot.x(), -0.08, 1e-12);
  EXPECT_NEAR(rot.z(), 0.1, 1e-12);
}

#include "icart/control/robot_frontend.hpp"

TEST(RobotFrontEnd, MeasurementMatchesTheComposedPoses) {
  const CasterKinematics kin(CasterGeometry{});
  const BaseTracker tr(BaseTrackerParams{});
  const Vec3 anchor(0.1, 0.8, 0.05), k(2e4, 2e4, 5e3);
  RobotFrontEnd fe(kin, tr, anchor, k);
  fe.reset(Vec3(3.0, -1.0, 0.7));
  const Vec3 f(12.0, -40.0, 3.0);
  const auto m = fe.measure(f);
  EXPECT_LT((m.control_point - BaseTracker::controlPoint(Vec3(3.0, -1.0, 0.7), anchor, f, k)).norm(), 1e-12);
  const Vec2 fw = rotate(0.7, f.head<2>());
  EXPECT_LT((m.wrench.head<2>() - fw).norm(), 1e-12);
}
