#include "icart/control/quintic.hpp"

#include <gtest/gtest.h>

using namespace icart::control;

TEST(QuinticMove, HasZeroVelocityAndAccelerationAtBothEnds) {
  const QuinticMove m(Vec3::Zero(), Vec3(0, 1, 0), 20.0, 1.0);
  for (double t : {1.0, 21.0}) {
    EXPECT_LT(m.at(t).vel.norm(), 1e-15);
    EXPECT_LT(m.at(t).acc.norm(), 1e-15);
  }
  EXPECT_NEAR(m.at(11.0).pos.y(), 0.5, 1e-12);
  EXPECT_NEAR(m.at(11.0).vel.y(), 1.875 / 20.0, 1e-12);  // peak 15/8 * L/T
  EXPECT_NEAR(m.at(30.0).pos.y(), 1.0, 1e-15);
}

TEST(QuinticMove, VelocityIsTheDerivativeOfPosition) {
  const QuinticMove m(Vec3(1, 2, 0), Vec3(2, 4, 0.5), 7.0);
  for (double t = 0.1; t < 7.0; t += 0.7) {
    const double h = 1e-6;
    EXPECT_NEAR((m.at(t + h).pos.y() - m.at(t - h).pos.y()) / (2 * h), m.at(t).vel.y(), 1e-7);
    EXPECT_NEAR((m.at(t + h).vel.x() - m.at(t - h).vel.x()) / (2 * h), m.at(t).acc.x(), 1e-7);
  }
}
