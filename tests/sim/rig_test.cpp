#include "icart/sim/rig.hpp"

#include <gtest/gtest.h>

using namespace icart::sim;
using icart::control::Vec3;

TEST(Stiction, HoldsBelowTheStaticLimitAndBreaksAwayAbove) {
  AssemblyParams p;  // 86 N rolling, x1.2 static = 103.2 N
  Assembly a(p, Vec3::Zero());
  for (int k = 0; k < 1000; ++k) a.step(1e-3, Vec3(0.0, 100.0, 0.0));
  EXPECT_EQ(a.pose(), Vec3::Zero());
  EXPECT_NEAR(a.friction().y(), -100.0, 1e-12);  // stiction balances the push
  for (int k = 0; k < 1000; ++k) a.step(1e-3, Vec3(0.0, 110.0, 0.0));
  // Moving: rolling friction 86 N, net 24 N on 146 kg for ~1 s.
  EXPECT_NEAR(a.twist().y(), 24.0 / 146.0 * 1.0, 2e-3);
  EXPECT_NEAR(a.friction().y(), -86.0, 1e-12);
}

TEST(Stiction, RollingFrictionStopsTheCarWithoutReversingIt) {
  AssemblyParams p;
  Assembly a(p, Vec3::Zero());
  for (int k = 0; k < 500; ++k) a.step(1e-3, Vec3(200.0, 0.0, 0.0));
  ASSERT_GT(a.twist().x(), 0.1);
  double last_x = a.pose().x();
  // A push below rolling friction decelerates it to a stop and it stays.
  for (int k = 0; k < 5000; ++k) {
    a.step(1e-3, Vec3(50.0, 0.0, 0.0));
    EXPECT_GE(a.twist().x(), 0.0);
    EXPECT_GE(a.pose().x(), last_x);
    last_x = a.pose().x();
  }
  EXPECT_EQ(a.twist().x(), 0.0);
}

TEST(Stiction, RotationSticksBelowTheStaticMoment) {
  AssemblyParams p;
  Assembly a(p, Vec3::Zero());
  for (int k = 0; k < 100; ++k) a.step(1e-3, Vec3(0.0, 0.0, 0.9 * p.static_factor * p.friction_torque));
  EXPECT_EQ(a.pose().z(), 0.0);
}

TEST(Coupling, DeflectionGivesARestoringWrenchAndItsReaction) {
  CouplingParams c;
  const Vec3 anchor(0.0, 0.8, 0.0);
  // Base 1 cm ahead (+y) of its anchor: the spring pulls the robot back.
  const CouplingWrench w = couplingWrench(c, anchor, Vec3(0.0, 0.81, 0.0), Vec3::Zero(), Vec3::Zero(), Vec3::Zero());
  EXPECT_NEAR(w.on_robot_body.y(), -c.stiffness.y() * 0.01, 1e-9);
  EXPECT_NEAR(w.on_assembly_world.y(), c.stiffness.y() * 0.01, 1e-9);
  // A sideways (x) deflection at 0.8 m gives the car a moment about its centre.
  const CouplingWrench m = couplingWrench(c, anchor, Vec3(0.01, 0.8, 0.0), Vec3::Zero(), Vec3::Zero(), Vec3::Zero());
  EXPECT_NEAR(m.on_assembly_world.x(), c.stiffness.x() * 0.01, 1e-9);
  EXPECT_NEAR(m.on_assembly_world.z(), -0.8 * c.stiffness.x() * 0.01, 1e-9);
}

TEST(SimBase, SteeringAndWheelsRespectTheirLimits) {
  icart::control::CasterGeometry g;
  CasterLimits lim{2.0, 5.0, 10.0};
  SimBase b(g, lim, Vec3::Zero(), 0.0);
  icart::control::CasterState cmd;
  cmd.steer = {1.5, 1.5};
  cmd.wheel_rate = {8.0, 8.0};
  b.command(cmd);
  for (int k = 0; k < 100; ++k) b.step(1e-3);
  EXPECT_NEAR(b.casters().steer[0], 0.2, 1e-9);      // 2 rad/s for 0.1 s
  EXPECT_NEAR(b.casters().wheel_rate[0], 0.5, 1e-9);  // 5 rad/s^2 for 0.1 s
}

TEST(Rig, IsDeterministicForASeed) {
  RigParams p;
  p.noise.force = 1.0;
  Rig a(p, Vec3::Zero()), b(p, Vec3::Zero());
  icart::control::CasterState cmd;
  cmd.steer = {1.57, 1.57};
  cmd.wheel_rate = {1.0, 1.0};
  for (int k = 0; k < 2000; ++k) {
    a.command(0, cmd);
    b.command(0, cmd);
    a.step(1e-3);
    b.step(1e-3);
    ASSERT_EQ(a.sensorWrench(1), b.sensorWrench(1));
  }
  EXPECT_EQ(a.assembly().pose(), b.assembly().pose());
  EXPECT_GT(a.assembly().pose().y(), 0.01);  // robot 0 dragged the car along
}
