#include <gtest/gtest.h>

#include <cmath>

#include "icart/layout/trajectory.hpp"

using namespace icart::layout;

namespace {
// x(t) = t^3 sampled exactly (Hermite reproduces cubics).
Trajectory cubic() {
  Trajectory tr;
  tr.dt = 0.5;
  for (int k = 0; k <= 4; ++k) {
    const double t = 10 + 0.5 * k, u = 0.5 * k;
    tr.samples.push_back({t, u * u * u, 1, 0.2, 3 * u * u, 0, 0, 6 * u, 0, 0});
  }
  return tr;
}
}  // namespace

TEST(Trajectory, SampleInterpolatesAndHolds) {
  const Trajectory tr = cubic();
  const auto s = sample(tr, 10.75);
  EXPECT_NEAR(s.pose.x, 0.75 * 0.75 * 0.75, 1e-12);
  EXPECT_NEAR(s.vx, 3 * 0.75 * 0.75, 1e-12);
  EXPECT_NEAR(s.ax, 6 * 0.75, 1e-12);
  EXPECT_DOUBLE_EQ(sample(tr, 0).pose.x, 0);
  EXPECT_DOUBLE_EQ(sample(tr, 100).pose.x, 8);
  EXPECT_DOUBLE_EQ(sample(tr, 100).vx, 0);
  EXPECT_DOUBLE_EQ(tr.duration(), 2);
}

TEST(Trajectory, JsonRoundTrip) {
  const Trajectory tr = cubic();
  const Trajectory back = trajectory_from_json(to_json(tr));
  ASSERT_EQ(back.samples.size(), tr.samples.size());
  EXPECT_DOUBLE_EQ(back.dt, tr.dt);
  EXPECT_DOUBLE_EQ(back.samples[3].vx, tr.samples[3].vx);
  EXPECT_DOUBLE_EQ(shifted(tr, 2).start_time(), 12);
}

TEST(Trajectory, MalformedJsonIsRefused) {
  EXPECT_THROW(trajectory_from_json("{"), std::invalid_argument);
  EXPECT_THROW(trajectory_from_json("{\"dt\": 1e999, \"samples\": []}"), std::invalid_argument);
  EXPECT_THROW(trajectory_from_json("{\"dt\": 0, \"samples\": []}"), std::invalid_argument);
  EXPECT_THROW(trajectory_from_json("{\"dt\": 0.1, \"samples\": [[1,2,3]]}"), std::invalid_argument);
  EXPECT_THROW(trajectory_from_json("{\"dt\": 0.1, \"samples\": [[0,0,0,0,0,0,0,0,0,0],[0.5,0,0,0,0,0,0,0,0,0]]}"),
               std::invalid_argument);
}
