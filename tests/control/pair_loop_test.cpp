// The linearised pair loop (control/pair_loop.hpp): the margin finder on
// loops whose margins are known in closed form, and the model's wiring
// against the paper's own result, eq. 16 with eq. 18.
#include "icart/control/pair_loop.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <functional>

using namespace icart::control::loop;
using cplx = std::complex<double>;

namespace {

constexpr double kPi = 3.14159265358979323846;
// The finder interpolates between samples of a 3000-point logarithmic grid
// over six decades (a step of 0.46 %): crossovers it places within 0.5 %,
// so margins to well under 0.1 dB and 0.5 degree.
constexpr double kGridDb = 0.1, kGridDeg = 0.5, kGridRelative = 5e-3;

Margins of(const std::function<cplx(cplx)>& l) {
  return margins_of(
      [&](double w) {
        const cplx v = l(cplx(0.0, w));
        return Response{v.real(), v.imag()};
      },
      1e-3, 1e3, 3000);
}

bool has_pole(const LoopReport& r, cplx p, double tol) {
  return std::any_of(r.poles.begin(), r.poles.end(), [&](cplx q) { return std::abs(q - p) < tol; });
}

}  // namespace

// L = K / (s (s + 1) (s + 2)): the phase is -180 degrees at omega = sqrt 2,
// where |L| = K / 6, so the gain margin is 20 log10(6 / K).
TEST(PairLoopMargins, GainMarginOfAThirdOrderLoop) {
  const Margins m = of([](cplx s) { return 4.0 / (s * (s + 1.0) * (s + 2.0)); });
  EXPECT_NEAR(m.gain_margin_db, 20.0 * std::log10(6.0 / 4.0), kGridDb);
  EXPECT_NEAR(m.phase_crossover_hz * 2.0 * kPi, std::sqrt(2.0), kGridRelative * std::sqrt(2.0));
}

// L = e^{-s tau} / s: |L| = 1 at omega = 1, with the phase -90 degrees -
// tau rad: the phase margin is 90 - tau (180 / pi) degrees, and the delay
// that closes the loop is pi / 2 - tau.
TEST(PairLoopMargins, PhaseAndDelayMarginOfADelayedIntegrator) {
  const double tau = 0.3;
  const Margins m = of([&](cplx s) { return std::exp(-s * tau) / s; });
  EXPECT_NEAR(m.phase_margin_deg, 90.0 - tau * 180.0 / kPi, kGridDeg);
  EXPECT_NEAR(m.delay_margin_s, kPi / 2.0 - tau, kGridRelative);
  EXPECT_NEAR(m.gain_crossover_hz * 2.0 * kPi, 1.0, kGridRelative);
}

TEST(PairLoopMargins, ALoopThatNeverCrossesHasInfiniteMargins) {
  const Margins m = of([](cplx s) { return 0.5 / (s + 1.0); });
  EXPECT_TRUE(std::isinf(m.gain_margin_db));
  EXPECT_TRUE(std::isinf(m.phase_margin_deg));
}

// With the base following its target exactly (no delay, no caster lag) and
// the deflection read without the damper's share, the follower's u is
// r + H r - 2 x_ef whatever the car does (docs/control.md, "Why eq. 16
// needs the minus sign"): the closed loop then holds the estimator's own
// poles, s^2 + 2 a s + 2 b = 0, at every mass.
TEST(PairLoopModel, TheFollowersEstimatorPolesAreTheDesignedOnes) {
  for (double mass : {146.0, 860.0, 2560.0}) {
    PairAxis p;
    p.mass = mass;
    p.control_delay_s = 0.0;
    p.link_delay_s = 0.0;
    p.caster_lag_s = 0.0;
    p.sensed_c = 0.0;
    p.estimator_a = 2.0;
    p.estimator_b = 3.0;
    const LoopReport r = analyse(p);
    const cplx disc = std::sqrt(cplx(p.estimator_a * p.estimator_a - 2.0 * p.estimator_b, 0.0));
    EXPECT_TRUE(has_pole(r, -p.estimator_a + disc, 1e-6)) << "mass " << mass;
    EXPECT_TRUE(has_pole(r, -p.estimator_a - disc, 1e-6)) << "mass " << mass;
    EXPECT_TRUE(r.stable);
  }
}

// The delays are where they are said to be: a delay margin at the link
// break is what extra link latency the loop takes, so adding that much
// latency (less a little) keeps it stable and adding a little more does not.
TEST(PairLoopModel, TheLinkDelayMarginIsTheLatencyThatDestabilises) {
  PairAxis p;
  p.mass = 2560.0;
  p.impedance_m *= 2560.0 / 146.0;
  p.impedance_d *= 2560.0 / 146.0;
  p.impedance_k *= 2560.0 / 146.0;
  const LoopReport r = analyse(p);
  ASSERT_TRUE(r.stable);
  const auto link = std::find_if(r.margins.begin(), r.margins.end(),
                                 [](const Margins& m) { return m.at == BreakPoint::kLink; });
  ASSERT_NE(link, r.margins.end());
  ASSERT_TRUE(std::isfinite(link->delay_margin_s));
  // The model's delay is a (2, 2) Pade approximant: good to about 1 %
  // of the phase where omega tau < 1, which is where these crossovers are.
  PairAxis shorter = p, longer = p;
  shorter.link_delay_s += 0.9 * link->delay_margin_s;
  longer.link_delay_s += 1.1 * link->delay_margin_s;
  EXPECT_TRUE(analyse(shorter).stable);
  EXPECT_FALSE(analyse(longer).stable);
}
