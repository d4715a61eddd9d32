// Proves the control step is real-time safe: across thousands of steps of
// the leader, the follower, the base tracker, the caster kinematics and the
// localisation filter there is no heap allocation and no mutex lock, and
// every step is noexcept.
//
// malloc/calloc/realloc and pthread_mutex_lock are replaced in this binary
// (tests/common/rt_counters.hpp); they count while a guard is armed.
#include "../common/rt_counters.hpp"
#include "icart/control/caster.hpp"
#include "icart/control/controllers.hpp"
#include "icart/control/pose_filter.hpp"
#include "icart/control/quintic.hpp"
#include "icart/control/robot_frontend.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <utility>

namespace rt = icart::test::rt;

using namespace icart::control;

class RealTime : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    ASSERT_NE(rt::realLock(), nullptr);
  }
};

TEST_F(RealTime, TheCountersSeeAllocationsAndLocks) {
  const auto c = rt::countAVectorAndAMutex();
  EXPECT_GE(c.allocs, 1);
  EXPECT_GE(c.locks, 1);
}

TEST_F(RealTime, ControlStepsNeverAllocateLockOrThrow) {
  ControllerParams p;
  p.impedance.M = Vec3(40, 40, 10).asDiagonal();
  p.impedance.D = Vec3(566, 566, 200).asDiagonal();
  p.impedance.K = Vec3(2000, 2000, 1000).asDiagonal();
  p.force_deadband = Vec3(1.5, 1.5, 0.6);
  p.mode = Compensation::kImproved;
  p.anchor = Vec2(0.0, 0.8);  // the garage's form: the impedance at the anchor, the deflection counted
  p.count_deflection = true;
  const LeaderController leader(p);
  const FollowerController follower(p);
  const BaseTracker tracker(BaseTrackerParams{});
  const CasterKinematics kin(CasterGeometry{});
  const QuinticMove move(Vec3::Zero(), Vec3(0, 1, 0), 20.0);
  const Vec3 v = Vec3::Zero();
  const ControlTarget ct{};
  const CasterState cs{};
  const std::array<double, 2> steer{};
  static_assert(noexcept(leader.step(std::declval<LeaderController::State&>(), v, v, v, v)));
  static_assert(noexcept(follower.step(std::declval<FollowerController::State&>(), v, v)));
  static_assert(noexcept(follower.step(std::declval<FollowerController::State&>(), v, v, false, v)));
  static_assert(noexcept(tracker.bodyTwist(ct, v, v)));
  static_assert(noexcept(kin.inverse(v, steer)));
  static_assert(noexcept(kin.forward(cs)));

  auto ls = leader.initial(Vec3::Zero());
  auto fs = follower.initial(Vec3::Zero());
  RobotFrontEnd fl(kin, tracker, Vec3(0, 0.8, 0), Vec3(2e4, 2e4, 5e3));
  RobotFrontEnd ff(kin, tracker, Vec3(0, -0.8, 0), Vec3(2e4, 2e4, 5e3));
  fl.reset(Vec3(0, 0.8, 0));
  ff.reset(Vec3(0, -0.8, 0));
  static_assert(noexcept(fl.update(cs, v, 1e-3)));
  static_assert(noexcept(fl.command(ct, cs)));
  PoseFilter filter;
  static_assert(noexcept(filter.record(0.0, v)));
  static_assert(noexcept(filter.fuse(0.0, v)));
  static_assert(noexcept(filter.applied()));
  CasterState cl, cf;
  double sink = 0.0;
  auto tick = [&](int k) {
    const auto ref = move.at(k * 1e-3);
    const Vec3 f(std::sin(k * 0.01), -40.0 + std::cos(k * 0.02), 0.1);
    const auto ml = fl.update(cl, f, 1e-3);
    const auto mf = ff.update(cf, f, 1e-3);
    const ControlTarget tl = leader.step(ls, ref.pos, ref.vel, ml.control_point, ml.wrench);
    const ControlTarget tf = follower.step(fs, ls.dx_fr, mf.wrench, false, mf.deflection);
    cl = fl.command(tl, cl);
    cf = ff.command(tf, cf);
    filter.record(k * 1e-3, ml.base_pose);  // the localisation, a fix every 100 ms
    if (k % 100 == 0 && filter.fuse(k * 1e-3 - 0.05, ml.base_pose + Vec3(0.002, -0.001, 0.0005))) filter.applied();
    sink += tl.pose.y() + tf.pose.y() + kin.forward(cl).x() + integrateTwist(ml.base_pose, Vec3(0, 1, 0), 1e-3).y();
  };
  tick(0);  // warm up outside the guard
  long allocs = 0, locks = 0;
  {
    rt::Guard g;
    for (int k = 1; k <= 20000; ++k) tick(k);
    allocs = rt::allocs;
    locks = rt::locks;
  }
  EXPECT_EQ(allocs, 0);
  EXPECT_EQ(locks, 0);
  EXPECT_TRUE(std::isfinite(sink));
}
