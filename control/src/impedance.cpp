#include "icart/control/impedance.hpp"

#include <Eigen/Cholesky>
#include <stdexcept>
#include <string>
#include <unsupported/Eigen/MatrixFunctions>

namespace icart::control {

bool isSymmetricPositiveDefinite(const Mat3& m) noexcept {
  if (!m.allFinite()) return false;
  const double scale = std::max(1.0, m.cwiseAbs().maxCoeff());
  if ((m - m.transpose()).cwiseAbs().maxCoeff() > 1e-9 * scale) return false;
  Eigen::LLT<Mat3> llt(m);
  return llt.info() == Eigen::Success;
}

ImpedanceModel::ImpedanceModel(const ImpedanceParams& params, double dt) : params_(params), dt_(dt) {
  if (!(dt > 0.0)) throw std::invalid_argument("impedance: dt must be positive");
  const std::pair<const char*, const Mat3*> mats[] = {{"M", &params.M}, {"D", &params.D}, {"K", &params.K}};
  for (const auto& [name, m] : mats) {
    if (!isSymmetricPositiveDefinite(*m))
      throw std::invalid_argument(std::string("impedance: ") + name + " is not symmetric positive definite");
  }
  const Mat3 minv = params.M.inverse();
  Eigen::Matrix<double, 9, 9> aug = Eigen::Matrix<double, 9, 9>::Zero();
  aug.block<3, 3>(0, 3) = Mat3::Identity();
  aug.block<3, 3>(3, 0) = -minv * params.K;
  aug.block<3, 3>(3, 3) = -minv * params.D;
  aug.block<3, 3>(3, 6) = minv;
  const Eigen::Matrix<double, 9, 9> e = (aug * dt).exp();
  ad_ = e.block<6, 6>(0, 0);
  bd_ = e.block<6, 3>(0, 6);
}

}  // namespace icart::control
