// Collision worlds and footprints: touching vs overlapping, FCL as the reference, the FCL
// box-distance regression (fcl#508), and the world following cars as they come and go.
#include <gtest/gtest.h>

#include <cstdlib>

#include "icart/planner/planner.hpp"
#include "lattice.hpp"
#include "world.hpp"

using namespace icart;
using namespace icart::planner::detail;
using layout::Box;

namespace {
layout::Layout demo() {
  const char* d = std::getenv("ICART_SOURCE_DIR");
  return layout::load_layout(std::string(d ? d : ".") + "/garages/demo.json");
}
}  // namespace

TEST(FclDistance, BoxBoxIsExactWithIndepSolver) {
  // fcl#508: with GST_LIBCCD this distance comes out as 3.162; GST_INDEP gives 3.0.
  const Box a{{0, 0, 0}, 2, 2}, b{{5, 0, 0}, 2, 2};
  EXPECT_NEAR(fcl_box_distance(a, b), 3.0, 1e-6);
  EXPECT_NEAR(fcl_box_distance(a, Box{{5, 5, 0}, 2, 2}), std::hypot(3.0, 3.0), 1e-6);
  EXPECT_NEAR(fcl_box_distance(a, Box{{1.5, 0, 0}, 1, 1}), 0.0, 1e-9);  // touching
}

TEST(Worlds, TouchingIsFreeOverlappingCollides) {
  const auto L = demo();
  FastWorld fast(L);
  FclWorld fcl(L);
  const Context ctx;
  // The no-go zone spans x 46..52, y 0..3; a 1 x 1 box just above it.
  auto probe = [&](double gap) { return Box{{49, 3.0 + 0.5 + gap, 0}, 1, 1}; };
  EXPECT_TRUE(fast.free(to_obb(probe(0.0)), ctx));    // touching
  EXPECT_TRUE(fast.free(to_obb(probe(0.001)), ctx));  // 1 mm gap
  EXPECT_FALSE(fcl.collides(probe(0.001), ctx));
  EXPECT_FALSE(fast.free(to_obb(probe(-0.001)), ctx));  // 1 mm overlap
  EXPECT_TRUE(fcl.collides(probe(-0.001), ctx));
  EXPECT_NEAR(fcl.distance(probe(0.25)), 0.25, 1e-6);
  // Outside the outline is a collision for both.
  EXPECT_FALSE(fast.free(to_obb(Box{{-0.2, 5, 0}, 1, 1}), ctx));
  EXPECT_TRUE(fcl.collides(Box{{-0.2, 5, 0}, 1, 1}, ctx));
}

TEST(Worlds, FastAndFclAgreeOnRandomBoxes) {
  const auto L = demo();
  FastWorld fast(L);
  FclWorld fcl(L);
  fast.set_car(0, layout::car_box(L.max_car, L.slots[0].pose));
  fcl.set_car(0, layout::car_box(L.max_car, L.slots[0].pose));
  Context ctx;
  ctx.add(Box{{30, 9, 0.3}, 2.3, 1.0});
  std::srand(3);
  int disagreements = 0, collisions = 0;
  for (int i = 0; i < 5000; ++i) {
    auto r = [] { return static_cast<double>(std::rand()) / RAND_MAX; };
    const Box b{{r() * 54, r() * 17.8, r() * 6.3}, 0.5 + 3 * r(), 0.5 + 2 * r()};
    const bool f = !fast.free(to_obb(b), ctx), c = fcl.collides(b, ctx);
    disagreements += f != c;
    collisions += c;
  }
  EXPECT_EQ(disagreements, 0);
  EXPECT_GT(collisions, 500);
}

TEST(Worlds, ExcludedSlotAndExtra) {
  const auto L = demo();
  FastWorld fast(L);
  FclWorld fcl(L);
  const Box car = layout::car_box(L.max_car, L.slots[2].pose);
  fast.set_car(2, car);
  fcl.set_car(2, car);
  Context ctx;
  EXPECT_FALSE(fast.free(to_obb(car), ctx));
  EXPECT_TRUE(fcl.collides(car, ctx));
  ctx.exclude_slot = 2;
  EXPECT_TRUE(fast.free(to_obb(car), ctx));
  EXPECT_FALSE(fcl.collides(car, ctx));
  fast.set_car(2, std::nullopt);
  fcl.set_car(2, std::nullopt);
  ctx.exclude_slot = -1;
  EXPECT_TRUE(fast.free(to_obb(car), ctx));
  EXPECT_FALSE(fcl.collides(car, ctx));
}

TEST(Footprints, RobotCarAndAssembly) {
  const auto L = demo();
  const Shape r = Shape::robot(L.robot);
  EXPECT_EQ(r.n, 1);
  EXPECT_NEAR(r.radius, std::hypot(1.15, 0.5), 1e-12);
  const Shape a = Shape::assembly(L.robot, L.max_car);
  ASSERT_EQ(a.n, 3);
  EXPECT_DOUBLE_EQ(a.parts[0].length, L.max_car.length);
  EXPECT_NEAR(a.parts[1].pose.y, layout::dock_offset(L.robot, L.max_car), 1e-12);
  EXPECT_NEAR(a.parts[2].pose.y, -layout::dock_offset(L.robot, L.max_car), 1e-12);
  // The docked robots leave exactly dock_gap to the car body.
  const auto parts = a.at({0, 0, 0}, 0);
  EXPECT_NEAR(parts[1].pose.y - parts[1].width / 2 - parts[0].width / 2, L.robot.dock_gap, 1e-12);
  EXPECT_NEAR(a.radius, layout::assembly_radius(L.robot, L.max_car), 1e-12);
  // Fast boxes match the plain ones.
  const auto o = a.obbs({3, 4, 0.7}, 0.1);
  const auto p = a.at({3, 4, 0.7}, 0.1);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(o[static_cast<std::size_t>(i)].x, p[static_cast<std::size_t>(i)].pose.x, 1e-12);
    EXPECT_NEAR(o[static_cast<std::size_t>(i)].hl * 2, p[static_cast<std::size_t>(i)].length, 1e-12);
  }
}

TEST(Planner, WorldFollowsCarsComingAndGoing) {
  planner::Planner p(demo());
  const auto& L = p.layout();
  const Box at_slot = layout::car_box(L.max_car, L.slots[4].pose);
  EXPECT_TRUE(p.footprint_free({at_slot}));
  p.park_car(L.slots[4].id, L.max_car);
  EXPECT_FALSE(p.footprint_free({at_slot}));
  EXPECT_TRUE(p.car_in(L.slots[4].id).has_value());
  p.remove_car(L.slots[4].id);
  EXPECT_TRUE(p.footprint_free({at_slot}));
  EXPECT_THROW(p.park_car("nope", L.max_car), std::invalid_argument);
  EXPECT_THROW(p.park_car(L.slots[0].id, layout::CarSpec{9, 3, 5, 2}), std::invalid_argument);
}

TEST(Lattice, DiscFloodProvesAWalledInPocketAndOnlyThat) {
  // Demo garage: home H3 lies in a pocket beside the ramp, behind H4. With a robot standing
  // on H4 (grown by the reservation margin) a robot on H3 is walled in; without it, not.
  const layout::Layout L = demo();
  FastWorld fast(L);
  Lattice lat(fast, Shape::robot(L.robot), 0.5, 16, 0.05, 1.5);
  std::uint64_t checks = 0;
  Context none;
  auto seeds_near = [&](const layout::Pose2& q) {
    std::vector<Lattice::Seed> out;
    for (int s : lat.near(q))
      if (lat.state_free(s, none, checks)) out.push_back({s, 0});
    return out;
  };
  // H3 itself is not on the lattice's grid: seed from the pocket's lattice column above it.
  const auto h3 = L.home_of("R3"), h4 = L.home_of("R4");
  std::vector<Lattice::Seed> pocket;
  for (double y = h3.y; y < h4.y - 1.3 && pocket.empty(); y += 0.25) pocket = seeds_near({h3.x, y, h3.theta});
  ASSERT_FALSE(pocket.empty());
  const auto aisle = seeds_near({30.25, 8.75, M_PI / 2});
  ASSERT_FALSE(aisle.empty());
  EXPECT_FALSE(lat.disc_separated(pocket, aisle, none, 100000));
  Context walled;
  walled.add(layout::inflated(layout::robot_box(L.robot, h4), 0.15));
  EXPECT_TRUE(lat.disc_separated(pocket, aisle, walled, 1500));
  EXPECT_TRUE(lat.disc_separated(aisle, pocket, walled, 1500));
  // Unsure (budget spent on the open side before meeting) is never "separated".
  EXPECT_FALSE(lat.disc_separated(aisle, seeds_near({5.25, 14.75, 0}), none, 10));
}
