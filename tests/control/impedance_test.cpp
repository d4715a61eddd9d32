#include "icart/control/impedance.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

using icart::control::ImpedanceModel;
using icart::control::ImpedanceParams;
using icart::control::Mat3;
using icart::control::Vec3;

namespace {

// Analytic step response of m x'' + d x' + k x = F from rest.
double stepResponse(double m, double d, double k, double F, double t) {
  const double wn = std::sqrt(k / m), zeta = d / (2.0 * std::sqrt(k * m)), xs = F / k;
  if (zeta < 1.0) {
    const double wd = wn * std::sqrt(1.0 - zeta * zeta);
    return xs * (1.0 - std::exp(-zeta * wn * t) * (std::cos(wd * t) + zeta / std::sqrt(1.0 - zeta * zeta) * std::sin(wd * t)));
  }
  if (zeta == 1.0) return xs * (1.0 - std::exp(-wn * t) * (1.0 + wn * t));
  const double s1 = -wn * (zeta - std::sqrt(zeta * zeta - 1.0)), s2 = -wn * (zeta + std::sqrt(zeta * zeta - 1.0));
  return xs * (1.0 + (s2 * std::exp(s1 * t) - s1 * std::exp(s2 * t)) / (s1 - s2));
}

}  // namespace

TEST(ImpedanceModel, StepResponseMatchesAnalyticAtEverySample) {
  // Three axes with different damping: under-, critically and over-damped.
  ImpedanceParams p;
  p.M = Vec3(40.0, 40.0, 10.0).asDiagonal();
  p.K = Vec3(2000.0, 2000.0, 1000.0).asDiagonal();
  p.D = Vec3(0.2 * 2.0 * std::sqrt(40.0 * 2000.0), 2.0 * std::sqrt(40.0 * 2000.0), 3.0 * 2.0 * std::sqrt(10.0 * 1000.0))
            .asDiagonal();
  const double dt = 1e-3;
  const ImpedanceModel model(p, dt);
  const Vec3 f(50.0, -30.0, 5.0);
  ImpedanceModel::State s;
  double worst = 0.0;
  for (int k = 1; k <= 5000; ++k) {
    model.step(s, f);
    for (int i = 0; i < 3; ++i) {
      const double ref = stepResponse(p.M(i, i), p.D(i, i), p.K(i, i), f(i), k * dt);
      worst = std::max(worst, std::abs(s.dx(i) - ref));
    }
  }
  // Exact zero-order-hold discretisation: only rounding error remains.
  EXPECT_LT(worst, 1e-9);
  EXPECT_NEAR(s.dx(1), f(1) / 2000.0, 1e-9);  // the critically damped axis has settled
}

TEST(ImpedanceModel, StaysStableForStiffCoarseSettings) {
  // w_n T = 3: forward Euler would explode; the exact map cannot.
  ImpedanceParams p;
  p.M = Mat3::Identity();
  p.K = 9e6 * Mat3::Identity();
  p.D = 100.0 * Mat3::Identity();
  const ImpedanceModel model(p, 1e-3);
  ImpedanceModel::State s;
  s.dx = Vec3(1.0, 1.0, 1.0);
  for (int k = 0; k < 10000; ++k) model.step(s, Vec3::Zero());
  EXPECT_LT(s.dx.norm(), 1e-3);
}

TEST(ImpedanceModel, CoupledMatricesMatchTheirDecoupledModes) {
  // A rotated diagonal system behaves like the diagonal one in rotated coordinates.
  const double c = std::cos(0.3), sn = std::sin(0.3);
  Mat3 r;
  r << c, -sn, 0, sn, c, 0, 0, 0, 1;
  ImpedanceParams diag;
  diag.M = Vec3(10, 20, 5).asDiagonal();
  diag.D = Vec3(300, 400, 100).asDiagonal();
  diag.K = Vec3(2000, 3000, 800).asDiagonal();
  ImpedanceParams rot{r * diag.M * r.transpose(), r * diag.D * r.transpose(), r * diag.K * r.transpose()};
  const ImpedanceModel a(diag, 1e-3), b(rot, 1e-3);
  ImpedanceModel::State sa, sb;
  const Vec3 f(10, 5, 1);
  for (int k = 0; k < 3000; ++k) {
    a.step(sa, r.transpose() * f);
    b.step(sb, f);
  }
  EXPECT_LT((r * sa.dx - sb.dx).norm(), 1e-9);
}

TEST(ImpedanceModel, RefusesNonPositiveDefiniteMatricesNamingThem) {
  ImpedanceParams p;
  p.K(1, 1) = -1.0;
  try {
    ImpedanceModel m(p, 1e-3);
    FAIL() << "accepted a negative stiffness";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("K"), std::string::npos) << e.what();
  }
  ImpedanceParams q;
  q.D(0, 1) = 0.5;  // not symmetric
  EXPECT_THROW(ImpedanceModel(q, 1e-3), std::invalid_argument);
  EXPECT_THROW(ImpedanceModel(ImpedanceParams{}, 0.0), std::invalid_argument);
}
