// The garage simulator's world: parked cars rest, two lifters carry a car as
// the assembly, one lifter alone cannot, and the FCL monitor records contacts.
#include "icart/sim/garage_world.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <string>

using namespace icart::sim;
using icart::control::Vec3;

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string source() {
  const char* s = std::getenv("ICART_SOURCE_DIR");
  return s ? s : ".";
}

GarageWorldOptions demo(std::vector<std::string> cars) {
  GarageWorldOptions o;
  o.layout = icart::layout::load_layout(source() + "/garages/demo.json");
  for (const auto& c : cars) o.cars.push_back(parseCarPlacement(c, o.layout));
  return o;
}

void drive(GarageWorld& w, int robot, const Vec3& body_twist, icart::hw::Lift lift = icart::hw::Lift::kKeep) {
  icart::control::CasterKinematics kin{icart::control::CasterGeometry{}};
  w.command(robot, kin.inverse(body_twist, w.encoders(robot).steer), lift);
}

Vec3 docked(const GarageWorld& w, const GarageWorldOptions& o, int car, int side) {
  const Vec3 c = w.carPose(car);
  const auto p = icart::layout::docked_pose(o.layout.robot, o.layout.max_car, {c.x(), c.y(), c.z()}, side);
  return {p.x, p.y, p.theta};
}

}  // namespace

TEST(GarageWorld, ParkedCarsRestAndNothingTouchesAtStart) {
  auto o = demo({"C1@A01", "C2@A02", "C3@IN1"});
  GarageWorld w(o);
  EXPECT_EQ(w.robotCount(), 4);
  EXPECT_EQ(w.carCount(), 3);
  const Vec3 c0 = w.carPose(0);
  for (int k = 0; k < 500; ++k) w.step(1e-3);
  EXPECT_EQ(w.carPose(0), c0);
  EXPECT_TRUE(w.contacts().empty()) << w.contacts().front().a << " / " << w.contacts().front().b;
  EXPECT_THROW(parseCarPlacement("C9@nowhere", o.layout), std::invalid_argument);
  EXPECT_THROW(parseCarPlacement("noat", o.layout), std::invalid_argument);
}

TEST(GarageWorld, MonitorRecordsARobotDrivenIntoTheWall) {
  GarageWorld w(demo({}));
  // R1 at home faces +y; its body y axis points to world -x, towards the west wall.
  for (int k = 0; k < 4000; ++k) {
    drive(w, 0, Vec3(0.0, 0.5, 0.0));
    w.step(1e-3);
  }
  ASSERT_FALSE(w.contacts().empty());
  EXPECT_EQ(w.contacts().front().a + "|" + w.contacts().front().b, "wall west|robot R1");
}

TEST(GarageWorld, TwoLiftersCarryTheCarAndItRestsWhenLowered) {
  auto o = demo({"C1@20,8.9,0"});
  // The mechanism, with the paper's cart's known friction: a real car rings
  // on the couplings (2,070 kg on 4e4 N/m, damping ratio 0.08) for longer
  // than this open-loop drive lasts.
  o.carriage.model = CarriageParams::Model::kPaperCart;
  GarageWorld w(o);
  w.setRobotPose(0, docked(w, o, 0, 1));
  w.setRobotPose(1, docked(w, o, 0, -1));
  for (int r : {0, 1}) drive(w, r, Vec3::Zero(), icart::hw::Lift::kUp);
  w.step(1e-3);
  ASSERT_TRUE(w.lifted(0));
  ASSERT_TRUE(w.lifted(1));
  EXPECT_TRUE(w.carCarried(0));
  // Casters start at 90 deg; drive both along the car's heading (+x).
  for (int k = 0; k < 4000; ++k) {
    for (int r : {0, 1}) drive(w, r, Vec3(0.3, 0.0, 0.0));
    w.step(1e-3);
  }
  const Vec3 moved = w.carPose(0);
  EXPECT_GT(moved.x(), 20.5);
  // It moves with the pair (open-loop casters turning from 90 deg drift it a little sideways).
  EXPECT_NEAR(moved.y(), 0.5 * (w.basePose(0).y() + w.basePose(1).y()), 0.01);
  EXPECT_NEAR(moved.x(), 0.5 * (w.basePose(0).x() + w.basePose(1).x()), 0.01);
  // The couplings carry the rolling friction between them (86 N by default).
  EXPECT_NEAR(w.sensorWrench(0).x() + w.sensorWrench(1).x(), -86.0, 15.0);
  for (int k = 0; k < 2000; ++k) {  // stop, then lower
    for (int r : {0, 1}) drive(w, r, Vec3::Zero(), k > 1500 ? icart::hw::Lift::kDown : icart::hw::Lift::kKeep);
    w.step(1e-3);
  }
  EXPECT_FALSE(w.carCarried(0));
  EXPECT_FALSE(w.lifted(0));
  const Vec3 rest = w.carPose(0);
  for (int k = 0; k < 1000; ++k) {
    for (int r : {0, 1}) drive(w, r, Vec3(0.0, r == 0 ? 0.3 : -0.3, 0.0));  // robots drive away sideways
    w.step(1e-3);
  }
  EXPECT_EQ(w.carPose(0), rest);  // resting on its tyres
  EXPECT_TRUE(w.contacts().empty()) << w.contacts().front().a << " / " << w.contacts().front().b;
}

TEST(GarageWorld, OneLifterAloneCannotMoveTheCar) {
  auto o = demo({"C1@20,8.9,0"});
  GarageWorld w(o);
  w.setRobotPose(0, docked(w, o, 0, 1));
  drive(w, 0, Vec3::Zero(), icart::hw::Lift::kUp);
  w.step(1e-3);
  ASSERT_TRUE(w.lifted(0));
  EXPECT_FALSE(w.carCarried(0));
  const Vec3 c0 = w.carPose(0);
  for (int k = 0; k < 1500; ++k) {
    drive(w, 0, Vec3(0.05, 0.0, 0.0));
    w.step(1e-3);
  }
  EXPECT_EQ(w.carPose(0), c0);
  EXPECT_LT(w.sensorWrench(0).x(), -200.0);  // its coupling strains against the resting car
}

TEST(GarageWorld, OdometryDriftScalesTheWheelEncoders) {
  auto o = demo({});
  o.odometry = {OdometryNoise{0.0, 0.02, 0.0}};
  GarageWorld w(o);
  for (int k = 0; k < 1000; ++k) {
    drive(w, 0, Vec3(0.2, 0.0, 0.0));
    drive(w, 1, Vec3(0.2, 0.0, 0.0));
    w.step(1e-3);
  }
  EXPECT_NEAR(w.encoders(0).wheel_rate[0], 1.02 * w.encoders(1).wheel_rate[0], 1e-9);
  (void)kPi;
}

TEST(GarageWorld, CarsArriveAndLeaveWithTheirOwnSize) {
  auto o = demo({"C1@A01:4.5x1.8"});
  GarageWorld w(o);
  w.addCar(parseCarPlacement("C2@IN1", o.layout));
  EXPECT_EQ(w.carCount(), 2);
  EXPECT_THROW(w.addCar(parseCarPlacement("C2@OUT1", o.layout)), std::invalid_argument);  // already in
  EXPECT_THROW(parseCarPlacement("C3@IN1:big", o.layout), std::invalid_argument);
  // The docked poses follow the car's own width: a 1.8 m car docks 5 cm closer.
  w.setRobotPose(0, [&] {
    const Vec3 c = w.carPose(0);
    icart::layout::CarSpec spec = o.layout.max_car;
    spec.length = 4.5;
    spec.width = 1.8;
    const auto p = icart::layout::docked_pose(o.layout.robot, spec, {c.x(), c.y(), c.z()}, 1);
    return Vec3(p.x, p.y, p.theta);
  }());
  drive(w, 0, Vec3::Zero(), icart::hw::Lift::kUp);
  w.step(1e-3);
  EXPECT_TRUE(w.lifted(0));
  EXPECT_THROW(w.removeCar("C1"), std::invalid_argument);  // held by a lifter
  w.removeCar("C2");
  EXPECT_FALSE(w.carPresent(1));
  EXPECT_THROW(w.removeCar("C2"), std::invalid_argument);
  for (int k = 0; k < 100; ++k) w.step(1e-3);
}

// A car's own assembly (CarriageParams::Model::kCar): its mass and both
// lifters', the car's yaw inertia and the lifters' at the docked offset,
// rolling friction of the coefficient times the weight, and its moment at
// the load wheels (half the wheelbase x track diagonal).
TEST(GarageWorld, ACarsAssemblyFollowsItsMassSizeAndTheRollingCoefficient) {
  auto o = demo({"KEI@A01:3.4x1.48:800", "SUV@A02:5.0x1.95:2300", "SEDAN@A03:4.6x1.8"});
  o.carriage.model = CarriageParams::Model::kCar;
  GarageWorld w(o);
  EXPECT_EQ(w.carMass(0), 800.0);
  EXPECT_EQ(w.carMass(1), 2300.0);
  EXPECT_EQ(w.carMass(2), icart::layout::nominal_car_mass_kg(4.6, 1.8));
  const AssemblyParams suv = w.carAssembly(1);
  const double m = 2300.0 + 2 * 30.0;
  EXPECT_DOUBLE_EQ(suv.mass, m);
  icart::layout::CarSpec spec = o.layout.max_car;
  spec.width = 1.95;
  const double offset = icart::layout::dock_offset(o.layout.robot, spec);
  EXPECT_NEAR(suv.inertia, 1.15 * 2300.0 * (25.0 + 1.95 * 1.95) / 12.0 + 2 * 30.0 * offset * offset, 1e-9);
  EXPECT_NEAR(suv.friction_force, 0.015 * m * kGravity, 1e-9);
  // Wheelbase and track scale with the car: 3.0 x 1.6 m for the 5.0 x 1.9 m max_car.
  EXPECT_NEAR(suv.friction_torque, suv.friction_force * 0.5 * std::hypot(3.0, 1.6 * 1.95 / 1.9), 1e-9);
  o.carriage.rolling_coefficient = 0.02;
  EXPECT_NEAR(GarageWorld(o).carAssembly(0).friction_force, 0.02 * 860.0 * kGravity, 1e-9);
  EXPECT_THROW(parseCarPlacement("C9@A01:4x1.8:x", o.layout), std::invalid_argument);
  auto bad = demo({"HEAVY@A01:5x1.9:3500"});
  EXPECT_THROW(GarageWorld{bad}, std::invalid_argument);
}

// By default each car is its own assembly; kPaperCart carries every car as
// the paper's rig (146 kg, 86 N).
TEST(GarageWorld, ByDefaultACarIsItsOwnAssemblyOrOnRequestThePapersCart) {
  auto o = demo({"SUV@A02:5.0x1.95:2300"});
  EXPECT_DOUBLE_EQ(GarageWorld(o).carAssembly(0).mass, 2360.0);
  o.carriage.model = CarriageParams::Model::kPaperCart;
  GarageWorld w(o);
  EXPECT_EQ(w.carAssembly(0).mass, AssemblyParams{}.mass);
  EXPECT_EQ(w.carAssembly(0).friction_force, AssemblyParams{}.friction_force);
}
