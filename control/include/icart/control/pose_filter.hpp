#pragma once
/// @file Odometry fused with absolute pose fixes (docs/agent.md,
/// "Localisation"). Real-time safe: fixed-size history, no allocation, no
/// exceptions.
///
/// Odometry drifts: a wheel whose radius is off by 1 % adds 1 cm of error
/// per metre driven. The filter estimates that error as a rigid correction
/// of the odometry's frame (PoseCorrection) with a Kalman filter on it,
/// one variance for the position (both axes) and one for the heading:
///  * between two fixes the error grows by what the drift allows over the
///    distance driven and the angle turned (fully correlated within the
///    interval: a bias, not a random walk), plus a small floor per second;
///  * a fix measured at t is compared with the estimate at t (the odometry
///    kept for the localiser's latency, through the current correction),
///    and the correction moves by K times the difference, K = P / (P + R),
///    R the fix's variance. A fix further off than gate_sigmas standard
///    deviations of the difference is ignored as an outlier.
/// The correction is applied by the caller to its odometry when it may move
/// (pending(), then applied()); until then it is the correction of what the
/// robot reports.
#include "icart/control/types.hpp"

#include <array>
#include <cstddef>
#include <cstdint>

namespace icart::control {

struct PoseFilterParams {
  /// Odometry's drift, 1 sigma: position error per metre driven [m/m],
  /// heading error per metre driven [rad/m] and per radian turned [rad/rad].
  double drift_per_m = 0.01;
  double heading_drift_per_m = 0.005;
  double heading_drift_per_rad = 0.01;
  /// Error growth at rest, 1 sigma per square root of a second (wheel
  /// creep, a fix's bias): keeps the gain from falling to zero when still.
  double floor_m_per_sqrt_s = 1e-3;
  double floor_rad_per_sqrt_s = 2e-4;
  /// The localiser's noise, 1 sigma.
  double fix_noise_m = 0.01;
  double fix_noise_rad = 0.2 * 3.14159265358979323846 / 180.0;
  /// The start pose's uncertainty, 1 sigma.
  double initial_sigma_m = 0.01;
  double initial_sigma_rad = 0.005;
  double gate_sigmas = 5.0;
};

/// A rigid correction of a pose in the world frame: rotated by `angle`
/// about the origin, then shifted by `offset`.
struct PoseCorrection {
  double angle = 0.0;
  Vec2 offset = Vec2::Zero();
  Vec3 apply(const Vec3& p) const noexcept;
  bool identity() const noexcept { return angle == 0.0 && offset.x() == 0.0 && offset.y() == 0.0; }
  /// This correction after `first`.
  PoseCorrection after(const PoseCorrection& first) const noexcept;
  PoseCorrection inverse() const noexcept;
};

class PoseFilter {
 public:
  /// Odometry kept to meet a late fix: this many control periods (1 s at 1 kHz).
  static constexpr std::size_t kHistory = 1024;

  explicit PoseFilter(const PoseFilterParams& params = {}) noexcept;

  /// Starts from a known pose (history cleared, variances initial).
  void reset(double t, const Vec3& odometry) noexcept;
  /// Each control period: the odometry at time t (with every applied
  /// correction in it).
  void record(double t, const Vec3& odometry) noexcept;
  /// A fix measured at `measured_t`. False if it was ignored: older than
  /// the history, or an outlier.
  bool fuse(double measured_t, const Vec3& fix) noexcept;

  /// What the odometry still lacks; the pose to report is pending().apply(odometry).
  const PoseCorrection& pending() const noexcept { return pending_; }
  /// The caller applied pending() to its odometry: the history follows it.
  void applied() noexcept;
  /// The part of pending() to apply now to `odometry`: the correction that
  /// moves it `fraction` (0..1) of the way to pending().apply(odometry),
  /// turned by that fraction of the angle. The history follows it, and
  /// pending() keeps the rest. A correction spread over several periods
  /// moves the robot's belief, and so its commands, smoothly.
  PoseCorrection take(double fraction, const Vec3& odometry) noexcept;

  /// The estimate's standard deviation: position (per axis) [m] and heading [rad].
  double sigma_m() const noexcept;
  double sigma_rad() const noexcept;
  std::uint64_t fixes_used() const noexcept { return used_; }
  std::uint64_t fixes_ignored() const noexcept { return ignored_; }
  const PoseFilterParams& params() const noexcept { return p_; }

 private:
  struct Entry {
    double t = 0.0;
    Vec3 pose = Vec3::Zero();
  };
  /// The recorded odometry at t (the newest entry not after it), in the
  /// frame of the corrections applied so far; false if none.
  bool odometry_at(double t, Vec3& out) const noexcept;
  void grow_variances() noexcept;

  PoseFilterParams p_;
  /// Odometry as recorded, before the corrections applied since (frame_):
  /// applying one moves no entry, so a period's cost stays constant.
  std::array<Entry, kHistory> history_{};
  PoseCorrection frame_;
  std::size_t newest_ = 0, count_ = 0;
  PoseCorrection pending_;
  double var_m_ = 0.0, var_rad_ = 0.0;
  // Driven since the last fix.
  double driven_m_ = 0.0, turned_rad_ = 0.0, since_s_ = 0.0;
  std::uint64_t used_ = 0, ignored_ = 0;
};

}  // namespace icart::control
