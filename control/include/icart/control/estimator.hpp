#pragma once
/// @file The follower's trajectory estimator (eqs. 5-8, 16) and the leader's
/// friction displacement (eqs. 17-18).
#include "icart/control/types.hpp"

namespace icart::control {

/// Gains of G(s) = (a s + b) / s^2; the closed loop from x_d to x_ef is
/// H(s) = (a s + b) / (s^2 + a s + b), stable for a > 0, b > 0.
/// The paper gives no values. a = b = 4 tracked the paper's move best but,
/// with the casters' steering-rate limit, left the pair unstable in most of
/// the garage's moves (turns in place, moves along the robots' long axis);
/// a = b = 2 keeps 182 of 192 sample moves stable (1.5: 190, but the
/// garage's transports ended less settled and brushed their own robots)
/// and the paper's pattern (docs/control.md, "What the steering limits cost").
struct EstimatorGains {
  double a = 2.0;
  double b = 2.0;
};

/// The double integrator G = (a s + b)/s^2 in a form that needs no
/// differentiation:   w' = b u,   x_ef' = a u + w.
/// Discretised exactly for u held over each period T (zero-order hold):
///   x_ef[k+1] = x_ef[k] + T w[k] + (a T + b T^2 / 2) u[k]
///   w[k+1]    = w[k] + b T u[k]
/// The same integrator serves the follower (u from forces, eq. 16) and the
/// leader's private copy of H (u = x_d - x_ef), so that the two agree
/// sample for sample when dx_fr reaches the follower without delay.
/// Real-time safe.
class EstimatorIntegrator {
 public:
  struct State {
    Vec3 x_ef = Vec3::Zero();  ///< estimate of the leader's reference
    Vec3 w = Vec3::Zero();     ///< integrator of b u
  };

  /// Throws std::invalid_argument unless a > 0, b > 0 and dt > 0.
  EstimatorIntegrator(const EstimatorGains& gains, double dt);

  /// Rate of the estimate for the input u (used as velocity feed-forward).
  Vec3 rate(const State& s, const Vec3& u) const noexcept { return gains_.a * u + s.w; }

  /// Advances one period with input u.
  void step(State& s, const Vec3& u) const noexcept {
    s.x_ef += dt_ * s.w + k1_ * u;
    s.w += k2_ * u;
  }

  const EstimatorGains& gains() const noexcept { return gains_; }
  double dt() const noexcept { return dt_; }

 private:
  EstimatorGains gains_;
  double dt_;
  double k1_;  // a T + b T^2 / 2
  double k2_;  // b T
};

/// How the follower forms the trajectory error dx_df it feeds to G.
enum class Compensation {
  kOff,        ///< dx_df = 2 dx_f            (paper experiment 1: dx_fr taken as 0)
  kOn,         ///< dx_df = 2 dx_f - dx_fr    (eq. 16 with the corrected sign)
  kPaperSign,  ///< dx_df = 2 dx_f + dx_fr    (eq. 16 as printed; does not converge)
  kImproved,   ///< as kOn at the follower; the leader also shifts its reference (docs/control.md)
};

/// Eq. 16: the follower's trajectory error from its own motion error dx_f
/// and the leader's friction displacement dx_fr (held between messages).
inline Vec3 trajectoryError(Compensation mode, const Vec3& dx_f, const Vec3& dx_fr) noexcept {
  switch (mode) {
    case Compensation::kOff:
      return 2.0 * dx_f;
    case Compensation::kPaperSign:
      return 2.0 * dx_f + dx_fr;
    case Compensation::kOn:
    case Compensation::kImproved:
      break;
  }
  return 2.0 * dx_f - dx_fr;
}

/// The leader's private copy of H(s), driven by its reference x_d. Its output
/// H x_d is what the follower's estimate would be with perfect compensation.
class ReferenceModel {
 public:
  using State = EstimatorIntegrator::State;
  ReferenceModel(const EstimatorGains& gains, double dt) : integ_(gains, dt) {}

  /// Starts the copy at rest at pose x0 (the follower starts from the same pose).
  static State initial(const Vec3& x0) noexcept { return {x0, Vec3::Zero()}; }

  /// Eq. 18: dx_fr = 2 x - x_d - H x_d, from the state before this period's update.
  static Vec3 frictionDisplacement(const State& s, const Vec3& x, const Vec3& x_d) noexcept {
    return poseDiff(x, x_d) + poseDiff(x, s.x_ef);
  }

  /// Advances H one period with the reference x_d.
  void step(State& s, const Vec3& x_d) const noexcept { integ_.step(s, poseDiff(x_d, s.x_ef)); }

 private:
  EstimatorIntegrator integ_;
};

}  // namespace icart::control
