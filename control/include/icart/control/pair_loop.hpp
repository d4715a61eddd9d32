#pragma once
/// @file The pair's loop, linearised on one axis, and its stability margins
/// (docs/control.md, "The linearised loop and its margins"). Design
/// analysis, not real-time code: it allocates.
///
/// One axis (a translation, or the yaw) of: the carried assembly; two
/// robots, each a velocity-controlled base behind a lag that stands for its
/// casters' steering-rate limit and a delay for its control period, coupled
/// to the assembly by a spring and damper; each robot's impedance model on
/// the force it senses; the base tracker; the follower's estimator G; the
/// leader's copy of H and its dx_fr (eq. 18) over the link's hold and
/// latency; in `improved` mode, the leader's reference shift. Rolling
/// friction is a constant force on the assembly: it sets the operating
/// point, not the loop, and is left out.
#include <cmath>
#include <complex>
#include <string_view>
#include <vector>

namespace icart::control::loop {

/// One axis of the pair at one operating point. Translation: kg, N/m,
/// N s/m. Yaw: kg m^2, N m/rad, N m s/rad. Each robot's values are its own.
struct PairAxis {
  double mass = 146.0;          ///< the carried assembly (car and lifters)
  double impedance_m = 40.0;    ///< M, on this axis at the car centre
  double impedance_d = 566.0;   ///< D
  double impedance_k = 2000.0;  ///< K
  /// The coupling's stiffness and damping seen at the car centre on this
  /// axis (yaw: the torsion plus the translation's at the anchor's lever).
  double coupling_k = 2e4;
  double coupling_c = 725.0;
  /// The part of it the robot's own sensor reads and turns into its
  /// deflection (yaw: the torsion alone; translation: all of it).
  double sensed_k = 2e4;
  double sensed_c = 725.0;
  double estimator_a = 2.0;
  double estimator_b = 2.0;
  double tracker_kp = 3.0;       ///< BaseTrackerParams::kp [1/s]
  double caster_lag_s = 0.0;     ///< first-order lag of the base's velocity (0: none)
  double control_delay_s = 1.5e-3;  ///< sensing to actuation (one period and its hold)
  double link_delay_s = 11e-3;   ///< dx_fr: half its hold (1 / (2 link rate)) plus latency
  bool count_deflection = true;  ///< the follower counts its deflection in u (and the leader in x)
  bool improved = false;         ///< the leader's reference shift (Compensation::kImproved)
  double improved_tau_s = 2.0;
};

/// Where the loop is opened. At each point the signal's consumers are given
/// an injected signal and the loop's own is read back: L = -(returned /
/// injected), so the loop closes as 1 + L = 0.
enum class BreakPoint { kLeaderForce, kFollowerForce, kLeaderBase, kFollowerBase, kEstimator, kLink };

/// "leader force", "follower force", "leader base", "follower base", "estimator", "link".
std::string_view break_point_name(BreakPoint p) noexcept;
inline constexpr BreakPoint kBreakPoints[] = {BreakPoint::kLeaderForce, BreakPoint::kFollowerForce,
                                              BreakPoint::kLeaderBase,  BreakPoint::kFollowerBase,
                                              BreakPoint::kEstimator,   BreakPoint::kLink};

/// The margins of the loop opened at one point. Infinite where the loop
/// never crosses (no phase crossover: an infinite gain margin).
struct Margins {
  BreakPoint at = BreakPoint::kLeaderForce;
  double gain_margin_db = 0.0;      ///< how far the gain may rise: smallest, over the phase crossovers below |L| = 1
  double phase_crossover_hz = 0.0;  ///< where it is
  /// How far the gain may fall (a conditionally stable loop: phase
  /// crossovers above |L| = 1).
  double gain_reduction_margin_db = 0.0;
  /// Smallest, over the gain crossovers: how far the phase is, either way,
  /// from -180 degrees (whether the closed loop is stable is its poles'
  /// business: LoopReport::stable).
  double phase_margin_deg = 0.0;
  double gain_crossover_hz = 0.0;
  double delay_margin_s = 0.0;      ///< extra delay at this point that would close the loop on -1
  int open_loop_unstable_poles = 0;  ///< of the opened loop (the margins above assume 0)
};

/// The closed loop's poles, and the margins at every break point.
struct LoopReport {
  bool stable = false;
  double max_real_part = 0.0;   ///< of the closed loop's poles [1/s]
  double min_damping = 1.0;     ///< smallest damping ratio among its oscillatory poles
  int states = 0;
  std::vector<std::complex<double>> poles;  ///< of the closed loop [1/s]
  std::vector<Margins> margins;  ///< in kBreakPoints' order
};

LoopReport analyse(const PairAxis& axis);

/// The margins of a loop given by its frequency response, for tests of the
/// method on loops known in closed form: `L(omega)` is evaluated on a
/// logarithmic grid from omega_min to omega_max [rad/s].
struct Response {
  double re = 0.0, im = 0.0;
};
template <class F>
Margins margins_of(F&& loop, double omega_min, double omega_max, int points);

// --- implementation detail of margins_of ---
Margins margins_from_samples(const std::vector<double>& omega, const std::vector<Response>& l);

template <class F>
Margins margins_of(F&& loop, double omega_min, double omega_max, int points) {
  std::vector<double> omega;
  std::vector<Response> l;
  for (int i = 0; i < points; ++i) {
    const double w = omega_min * std::pow(omega_max / omega_min, static_cast<double>(i) / (points - 1));
    omega.push_back(w);
    l.push_back(loop(w));
  }
  return margins_from_samples(omega, l);
}

}  // namespace icart::control::loop
