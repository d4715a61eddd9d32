#pragma once
/// @file The 3-DOF impedance (admittance) model of eqs. 1-2.
#include "icart/control/types.hpp"

#include <Eigen/Core>

namespace icart::control {

/// Parameters of M ddx + D dx' + K dx = f, each a 3x3 symmetric positive
/// definite matrix (translation in N/m-type units, rotation in N m/rad-type).
struct ImpedanceParams {
  Mat3 M = Mat3::Identity();
  Mat3 D = Mat3::Identity();
  Mat3 K = Mat3::Identity();
};

/// Discrete-time impedance model.
///
/// Continuous model, state s = [dx; dv]:
///   s' = A s + B f,  A = [0 I; -M^-1 K  -M^-1 D],  B = [0; M^-1].
/// It is discretised exactly for a force held constant over each period T
/// (zero-order hold): s[k+1] = Ad s[k] + Bd f[k] with
///   [Ad Bd; 0 I] = exp([A B; 0 0] T).
/// The exact discretisation keeps the continuous poles (mapped by e^{pT}),
/// so it is stable for every positive definite M, D, K and every T, and its
/// step response matches the analytic one at the sample instants.
///
/// The object is immutable after construction; the state lives in State.
/// step() is real-time safe: no allocation, no locks, no exceptions.
class ImpedanceModel {
 public:
  /// Motion error dx (x - target) and its rate.
  struct State {
    Vec3 dx = Vec3::Zero();
    Vec3 dv = Vec3::Zero();
  };

  /// Throws std::invalid_argument if M, D or K is not symmetric positive
  /// definite or dt is not positive; the message names the matrix.
  ImpedanceModel(const ImpedanceParams& params, double dt);

  /// Advances the state one period with the measured wrench f.
  void step(State& s, const Vec3& f) const noexcept {
    const Eigen::Matrix<double, 6, 1> x = (Eigen::Matrix<double, 6, 1>() << s.dx, s.dv).finished();
    const Eigen::Matrix<double, 6, 1> n = ad_ * x + bd_ * f;
    s.dx = n.head<3>();
    s.dv = n.tail<3>();
  }

  const ImpedanceParams& params() const noexcept { return params_; }
  double dt() const noexcept { return dt_; }

 private:
  ImpedanceParams params_;
  double dt_;
  Eigen::Matrix<double, 6, 6> ad_;
  Eigen::Matrix<double, 6, 3> bd_;
};

/// True if m is symmetric (to 1e-9 relative) and positive definite.
bool isSymmetricPositiveDefinite(const Mat3& m) noexcept;

}  // namespace icart::control
