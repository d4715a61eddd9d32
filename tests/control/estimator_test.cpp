#include "icart/control/controllers.hpp"
#include "icart/control/estimator.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace icart::control;

TEST(FollowerEstimator, ConvergesOnRampWithZeroSteadyError) {
  // H = (as+b)/(s^2+as+b) is type 2: a ramp is followed with no steady error.
  const ReferenceModel h({4.0, 4.0}, 1e-3);
  auto s = ReferenceModel::initial(Vec3::Zero());
  const Vec3 v(0.05, -0.02, 0.01);
  double err_at_1s = 0.0;
  for (int k = 0; k < 30000; ++k) {
    const Vec3 x_d = v * (k * 1e-3);
    h.step(s, x_d);
    if (k == 1000) err_at_1s = (x_d - s.x_ef).norm();
  }
  const Vec3 x_d_end = v * (30000 * 1e-3);
  EXPECT_GT(err_at_1s, 1e-4);  // it did have something to converge from
  EXPECT_LT((x_d_end - s.x_ef).norm(), 1e-6);
}

TEST(FollowerEstimator, RefusesNonPositiveGains) {
  EXPECT_THROW(EstimatorIntegrator({0.0, 1.0}, 1e-3), std::invalid_argument);
  EXPECT_THROW(EstimatorIntegrator({1.0, -1.0}, 1e-3), std::invalid_argument);
}

namespace {
// A wobbly "actual pose" unrelated to x_d: eq. 18's identity must not depend on it.
Vec3 wobble(double t) { return {0.1 * std::sin(1.3 * t), 0.5 * t + 0.02 * std::cos(7.0 * t), 0.05 * std::sin(0.7 * t)}; }
Vec3 reference(double t) { return {0.0, 0.5 * t - 0.1 * std::sin(0.5 * t), 0.02 * t}; }
}  // namespace

TEST(FrictionDisplacement, Eq18MakesTheFollowerEstimateEqualHxd) {
  // Leader: dx_fr = 2x - x_d - H x_d with its own copy of H. Follower:
  // u = 2 dx_f - dx_fr with dx_f = x - x_ef. Then x_ef = H x_d exactly,
  // whatever x does (corrected sign of eq. 16).
  const double dt = 1e-3;
  const EstimatorGains g{4.0, 4.0};
  const ReferenceModel h(g, dt);
  const EstimatorIntegrator follower(g, dt);
  auto hs = ReferenceModel::initial(Vec3::Zero());
  EstimatorIntegrator::State fs;
  double worst = 0.0;
  for (int k = 0; k < 20000; ++k) {
    const double t = k * dt;
    const Vec3 x = wobble(t), x_d = reference(t);
    const Vec3 dx_fr = ReferenceModel::frictionDisplacement(hs, x, x_d);
    const Vec3 u = trajectoryError(Compensation::kOn, x - fs.x_ef, dx_fr);
    follower.step(fs, u);
    h.step(hs, x_d);
    worst = std::max(worst, (fs.x_ef - hs.x_ef).norm());
  }
  EXPECT_LT(worst, 1e-9);
}

namespace {
// Quasi-static pair (eq. 14 settled): both robots have stiffness K to their
// targets and carry rolling friction, so the car sits at the mean of the
// two references displaced by the friction compliance delta = K^-1 f_fr / 2.
double finalGap(Compensation mode) {
  const double dt = 1e-3;
  const EstimatorGains g{4.0, 4.0};
  const ReferenceModel h(g, dt);
  const EstimatorIntegrator follower(g, dt);
  auto hs = ReferenceModel::initial(Vec3::Zero());
  EstimatorIntegrator::State fs;
  const Vec3 delta(0.0, -0.02, 0.0);
  for (int k = 0; k < 20000; ++k) {
    const Vec3 x_d = reference(k * dt);
    const Vec3 x = 0.5 * (x_d + fs.x_ef) + delta;
    const Vec3 dx_fr = ReferenceModel::frictionDisplacement(hs, x, x_d);
    follower.step(fs, trajectoryError(mode, x - fs.x_ef, dx_fr));
    h.step(hs, x_d);
  }
  return (fs.x_ef - hs.x_ef).norm();
}
}  // namespace

TEST(FrictionDisplacement, PrintedSignOfEq16DoesNotConverge) {
  // dx_df = 2 dx_f + dx_fr leaves G integrating 4 delta open loop: x_ef runs
  // away quadratically. The corrected sign keeps x_ef on H x_d.
  EXPECT_GT(finalGap(Compensation::kPaperSign), 10.0);
  EXPECT_LT(finalGap(Compensation::kOn), 1e-9);
  // Without compensation x_ef converges, but to a biased value (2 delta).
  EXPECT_NEAR(finalGap(Compensation::kOff), 0.04, 1e-3);
}

TEST(LeaderFollower, AtRestWithNoForceNothingMoves) {
  ControllerParams p;
  p.impedance.M = Vec3(40, 40, 10).asDiagonal();
  p.impedance.D = Vec3(566, 566, 200).asDiagonal();
  p.impedance.K = Vec3(2000, 2000, 1000).asDiagonal();
  const LeaderController l(p);
  const FollowerController f(p);
  const Vec3 x0(1.0, 2.0, 0.3);
  auto ls = l.initial(x0);
  auto fs = f.initial(x0);
  ControlTarget tl, tf;
  for (int k = 0; k < 1000; ++k) {
    tl = l.step(ls, x0, Vec3::Zero(), x0, Vec3::Zero());
    tf = f.step(fs, ls.dx_fr, Vec3::Zero());
  }
  EXPECT_LT((tl.pose - x0).norm(), 1e-12);
  EXPECT_LT((tf.pose - x0).norm(), 1e-12);
  EXPECT_LT(tf.rate.norm(), 1e-12);
}

TEST(LeaderFollower, DeadbandRemovesSmallForcesOnly) {
  const Vec3 band(1.5, 1.5, 0.6);
  EXPECT_EQ(deadband(Vec3(1.0, -1.4, 0.5), band), Vec3::Zero());
  const Vec3 out = deadband(Vec3(10.0, -3.0, 1.0), band);
  EXPECT_DOUBLE_EQ(out.x(), 8.5);
  EXPECT_DOUBLE_EQ(out.y(), -1.5);
  EXPECT_NEAR(out.z(), 0.4, 1e-15);
}

TEST(LeaderFollower, FollowerEstimateHoldsWhileTheReferenceIsAtRest) {
  ControllerParams p;
  p.impedance.M = Vec3(40, 40, 10).asDiagonal();
  p.impedance.D = Vec3(566, 566, 200).asDiagonal();
  p.impedance.K = Vec3(2000, 2000, 1000).asDiagonal();
  const FollowerController f(p);
  auto s = f.initial(Vec3::Zero());
  // A constant push would walk the estimate away through G...
  auto moving = s;
  for (int k = 0; k < 2000; ++k) f.step(moving, Vec3::Zero(), Vec3(0, 20, 0), false);
  EXPECT_GT(moving.est.x_ef.norm(), 0.01);
  // ...but with the reference at rest the estimate holds.
  for (int k = 0; k < 2000; ++k) f.step(s, Vec3::Zero(), Vec3(0, 20, 0), true);
  EXPECT_EQ(s.est.x_ef, Vec3::Zero());
  EXPECT_EQ(s.est.w, Vec3::Zero());
}

TEST(LeaderFollower, LeaderReportsRestOnlyAfterTheSettleTime) {
  ControllerParams p;
  p.rest_settle_time = 0.5;
  const LeaderController l(p);
  auto s = l.initial(Vec3::Zero());
  EXPECT_TRUE(s.reference_at_rest);  // before any motion
  l.step(s, Vec3::Zero(), Vec3(0, 0.1, 0), Vec3::Zero(), Vec3::Zero());
  EXPECT_FALSE(s.reference_at_rest);
  for (int k = 0; k < 499; ++k) l.step(s, Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero());
  EXPECT_FALSE(s.reference_at_rest);
  l.step(s, Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero());
  EXPECT_TRUE(s.reference_at_rest);
}
