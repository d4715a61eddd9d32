// The impedance at the anchor, and the follower's motion error that counts
// its coupling's deflection (docs/control.md, "Real masses").
#include "icart/control/controllers.hpp"
#include "icart/control/robot_frontend.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace icart::control;

namespace {
ControllerParams params(const Vec2& anchor) {
  ControllerParams p;
  p.impedance.M = Vec3(40, 40, 10).asDiagonal();
  p.impedance.D = Vec3(566, 566, 253).asDiagonal();
  p.impedance.K = Vec3(2000, 2000, 1600).asDiagonal();
  p.anchor = anchor;
  return p;
}
/// The wrench at the car centre of a pull F (world frame) at a point r from
/// it: the same force, and its lever's moment r x F.
Vec3 pull_at(const Vec2& r, const Vec2& F) { return {F.x(), F.y(), r.x() * F.y() - r.y() * F.x()}; }
/// The leader's target after 20 s at rest under a constant wrench f.
Vec3 settled_leader_offset(const ControllerParams& p, const Vec3& f) {
  const LeaderController leader(p);
  auto s = leader.initial(Vec3::Zero());
  ControlTarget t;
  for (int k = 0; k < 20000; ++k) t = leader.step(s, Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), f);
  return t.pose;
}
}  // namespace

// A robot 1.5 m to the car's left pulling 300 N along it: at the car centre
// that is 300 N and -450 N m. With the paper's diagonal at the centre the
// model turns by -450 / 1600 rad; diagonal at the anchor it moves the
// anchor by F/K and does not turn.
TEST(ImpedanceAtAnchor, APullAlongTheCarMovesTheModelWithoutTurningIt) {
  const Vec2 r(0.0, 1.5), F(300.0, 0.0);
  const Vec3 centre = settled_leader_offset(params(Vec2::Zero()), pull_at(r, F));
  EXPECT_NEAR(centre.z(), -450.0 / 1600.0, 1e-6);
  const Vec3 anchor = settled_leader_offset(params(r), pull_at(r, F));
  EXPECT_NEAR(anchor.z(), 0.0, 1e-9);
  EXPECT_NEAR(anchor.x(), 300.0 / 2000.0, 1e-6);
  EXPECT_NEAR(anchor.y(), 0.0, 1e-9);
}

// A moment at the anchor (the coupling's own torsion) turns the model about
// the anchor: the car centre moves by the rotation's lever.
TEST(ImpedanceAtAnchor, AMomentAtTheAnchorTurnsTheModelAboutTheAnchor) {
  const Vec2 r(0.0, 1.5);
  const Vec3 d = settled_leader_offset(params(r), Vec3(0.0, 0.0, 160.0));
  const double phi = 160.0 / 1600.0;
  EXPECT_NEAR(d.z(), phi, 1e-6);
  // The centre, seen from the anchor turned by phi: -phi x r.
  EXPECT_NEAR(d.x(), phi * r.y(), 1e-6);
  EXPECT_NEAR(d.y(), -phi * r.x(), 1e-9);
}

TEST(ImpedanceAtAnchor, TheAnchorTurnsWithTheCar) {
  // The same pull on a car heading +90 degrees: the anchor is then 1.5 m
  // towards -x, and a pull along the car is along +y.
  const Vec2 r_world(-1.5, 0.0), F(0.0, 300.0);
  const LeaderController leader(params(Vec2(0.0, 1.5)));
  const Vec3 x(0.0, 0.0, M_PI / 2);
  auto s = leader.initial(x);
  ControlTarget t;
  for (int k = 0; k < 20000; ++k) t = leader.step(s, x, Vec3::Zero(), x, pull_at(r_world, F));
  EXPECT_NEAR(t.pose.z(), M_PI / 2, 1e-9);
  EXPECT_NEAR(t.pose.y(), 300.0 / 2000.0, 1e-6);
}

// The follower's trajectory error u counts its coupling's deflection with
// ControllerParams::count_deflection, and only then.
TEST(CountDeflection, TheFollowersErrorCountsItsCouplingsDeflection) {
  ControllerParams p = params(Vec2::Zero());
  const Vec3 defl(0.01, -0.002, 0.004), dx_fr(0.003, 0.0, 0.0), f = Vec3::Zero();
  FollowerController plain(p);
  auto s0 = plain.initial(Vec3::Zero());
  plain.step(s0, dx_fr, f, false, defl);
  EXPECT_TRUE(s0.u.isApprox(-dx_fr));  // at rest, no force: u = 2 * 0 - dx_fr
  p.count_deflection = true;
  FollowerController counting(p);
  auto s1 = counting.initial(Vec3::Zero());
  counting.step(s1, dx_fr, f, false, defl);
  EXPECT_TRUE(s1.u.isApprox(2.0 * defl - dx_fr));
}

// The front end's deflection is the car centre seen through the deflected
// coupling less the one a rigid coupling gives.
TEST(CountDeflection, TheFrontEndReportsTheDeflectionAtTheControlPoint) {
  const CasterKinematics kin{CasterGeometry{}};
  const BaseTracker tracker{BaseTrackerParams{}};
  const Vec3 k(2e4, 2e4, 5e4);
  RobotFrontEnd fe(kin, tracker, Vec3(0.0, -1.5, 0.0), k);
  fe.reset(Vec3(0.0, -1.5, 0.0));  // the car at the origin
  const Vec3 w(200.0, 0.0, 500.0);  // body frame: 1 cm along x, 0.01 rad
  const auto m = fe.measure(w);
  const auto rigid = fe.measure(Vec3::Zero());
  EXPECT_TRUE(m.deflection.isApprox(m.control_point - rigid.control_point, 1e-12));
  EXPECT_NEAR(m.deflection.z(), 0.01, 1e-12);
  // The lifter's 0.01 rad swings the car centre, 1.5 m to its left, by
  // 1.5 cm back along x; its 1 cm along x carries it forwards.
  EXPECT_NEAR(m.deflection.x(), 0.01 - 1.5 * std::sin(0.01), 1e-9);
  EXPECT_TRUE(rigid.deflection.isZero(1e-15));
}
