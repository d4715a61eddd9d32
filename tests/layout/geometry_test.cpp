#include <gtest/gtest.h>

#include <numbers>

#include "icart/layout/geometry.hpp"

using namespace icart::layout;

TEST(Geometry, TouchingBoxesDoNotOverlap) {
  const Box a{{0, 0, 0}, 2, 1};
  EXPECT_FALSE(overlaps(a, Box{{2, 0, 0}, 2, 1}));      // edge to edge
  EXPECT_FALSE(overlaps(a, Box{{2, 1, 0}, 2, 1}));      // corner to corner
  EXPECT_TRUE(overlaps(a, Box{{1.999, 0, 0}, 2, 1}));   // 1 mm overlap
  EXPECT_FALSE(overlaps(a, Box{{2.001, 0, 0}, 2, 1}));  // 1 mm gap
}

TEST(Geometry, RotatedBoxes) {
  const Box a{{0, 0, 0}, 2, 2};
  // A diamond whose corner is 0.05 m from a's edge.
  const double h = std::sqrt(2.0) / 2;
  EXPECT_FALSE(overlaps(a, Box{{1.05 + h, 0, std::numbers::pi / 4}, 1, 1}));
  EXPECT_TRUE(overlaps(a, Box{{0.95 + h, 0, std::numbers::pi / 4}, 1, 1}));
  // Separated only along a diagonal axis (the case a pure AABB test gets wrong).
  EXPECT_FALSE(overlaps(Box{{0, 0, std::numbers::pi / 4}, 4, 0.2}, Box{{1.2, -1.2 + 0.0, std::numbers::pi / 4}, 4, 0.2}));
}

TEST(Geometry, ComposeAndWrap) {
  const Pose2 p = compose({1, 1, std::numbers::pi / 2}, {1, 0, 0});
  EXPECT_NEAR(p.x, 1, 1e-12);
  EXPECT_NEAR(p.y, 2, 1e-12);
  EXPECT_NEAR(wrap_angle(3 * std::numbers::pi), std::numbers::pi, 1e-12);
  EXPECT_NEAR(wrap_angle(-std::numbers::pi / 2 - 2 * std::numbers::pi), -std::numbers::pi / 2, 1e-12);
}

TEST(Geometry, InsideOutline) {
  EXPECT_TRUE(inside(Box{{1, 1, 0}, 2, 2}, {0, 0}, {2, 2}));
  EXPECT_FALSE(inside(Box{{1, 1, 0.1}, 2, 2}, {0, 0}, {2, 2}));
}
