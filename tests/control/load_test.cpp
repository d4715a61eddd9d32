// Gains that follow the carried load: each axis keeps the natural frequency
// and damping ratio it was tuned with, and the displacement under a force
// that grows with the load stays the same.
#include "icart/control/load.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

using namespace icart::control;

namespace {
ControllerParams tuned() {
  ControllerParams p;
  p.impedance.M = Vec3(40, 40, 10).asDiagonal();
  p.impedance.D = Vec3(566, 566, 253).asDiagonal();
  p.impedance.K = Vec3(2000, 2000, 1600).asDiagonal();
  p.estimator = {2.0, 2.0};
  return p;
}
double omega(const ImpedanceParams& z, int i) { return std::sqrt(z.K(i, i) / z.M(i, i)); }
double zeta(const ImpedanceParams& z, int i) { return z.D(i, i) / (2.0 * std::sqrt(z.K(i, i) * z.M(i, i))); }
}  // namespace

TEST(ScaleForLoad, EachAxisKeepsItsNaturalFrequencyAndDamping) {
  const Load cart{146.0, 50.0}, suv{2360.0, 5900.0};
  const ControllerParams p = scale_for_load(tuned(), cart, suv);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(omega(p.impedance, i), omega(tuned().impedance, i), 1e-12);
    EXPECT_NEAR(zeta(p.impedance, i), zeta(tuned().impedance, i), 1e-12);
  }
  // Translation follows the mass, rotation the inertia.
  EXPECT_NEAR(p.impedance.K(0, 0), 2000.0 * 2360.0 / 146.0, 1e-9);
  EXPECT_NEAR(p.impedance.K(2, 2), 1600.0 * 5900.0 / 50.0, 1e-9);
  EXPECT_NEAR(p.impedance.M(1, 1), 40.0 * 2360.0 / 146.0, 1e-9);
  // A force proportional to the mass (friction, m a) displaces the model as much as before.
  const double f0 = 0.015 * 146.0 * 9.81, f1 = 0.015 * 2360.0 * 9.81;
  EXPECT_NEAR(f1 / p.impedance.K(0, 0), f0 / tuned().impedance.K(0, 0), 1e-12);
  // The estimator and the rest are left as tuned.
  EXPECT_EQ(p.estimator.a, 2.0);
  EXPECT_EQ(p.estimator.b, 2.0);
}

TEST(ScaleForLoad, TheTunedLoadGivesTheTunedGains) {
  const ControllerParams p = scale_for_load(tuned(), {146.0, 50.0}, {146.0, 50.0});
  EXPECT_TRUE(p.impedance.K.isApprox(tuned().impedance.K, 1e-15));
  EXPECT_TRUE(p.impedance.D.isApprox(tuned().impedance.D, 1e-15));
  EXPECT_TRUE(p.impedance.M.isApprox(tuned().impedance.M, 1e-15));
}

TEST(ScaleForLoad, ALoadThatIsNotPositiveIsRefused) {
  EXPECT_THROW(scale_for_load(tuned(), {146.0, 50.0}, {0.0, 50.0}), std::invalid_argument);
  EXPECT_THROW(scale_for_load(tuned(), {146.0, 0.0}, {1500.0, 3000.0}), std::invalid_argument);
}
