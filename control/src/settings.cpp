#include "icart/control/settings.hpp"

#include "icart/settings/strict_json.hpp"

#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace icart::control {

using nlohmann::json;

ControlSettings default_control_settings() {
  ControlSettings s;
  ControllerParams& c = s.controller;
  c.impedance.M = Vec3(40.0, 40.0, 10.0).asDiagonal();
  // Yaw 1600 N m/rad (damping 253, the same damping ratio as 1000 / 200):
  // in the garage a robot pulls the car along its length from 1.475 m to its
  // side, so its own pull is a moment at the car centre (100 N: 148 N m);
  // at 1000 each robot's yaw gave way to it, the two robots turned against
  // the car and each other at the start of a transport and touched it (4 of
  // 12 docked starts in GarageExecutor's probe), or the pair went unstable.
  // 1500-1750 gave no contact in 12 of 12; 2000 and above lost the follower
  // on a 3 m arc (tracking error limit), 6000 touched in every start.
  c.impedance.D = Vec3(566.0, 566.0, 253.0).asDiagonal();
  c.impedance.K = Vec3(2000.0, 2000.0, 1600.0).asDiagonal();
  c.estimator = {2.0, 2.0};  // see EstimatorGains
  c.improved_tau = 2.0;
  c.improved_min_speed = 0.005;
  c.force_deadband = Vec3(1.5, 1.5, 0.6);
  return s;
}

namespace {

json vec(const Vec3& v) { return json::array({v.x(), v.y(), v.z()}); }
json mat(const Mat3& m) {
  json a = json::array();
  for (int r = 0; r < 3; ++r) a.push_back(json::array({m(r, 0), m(r, 1), m(r, 2)}));
  return a;
}
Vec3 to_vec(const json& j) { return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()}; }
Mat3 to_mat(const json& j) {
  Mat3 m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = j[static_cast<std::size_t>(r)][static_cast<std::size_t>(c)].get<double>();
  return m;
}

json settings_value(const ControlSettings& s) {
  const ControllerParams& c = s.controller;
  return json{{"M", mat(c.impedance.M)},
              {"D", mat(c.impedance.D)},
              {"K", mat(c.impedance.K)},
              {"a", c.estimator.a},
              {"b", c.estimator.b},
              {"improved_tau_s", c.improved_tau},
              {"improved_min_speed_mps", c.improved_min_speed},
              {"rest_settle_s", c.rest_settle_time},
              {"rest_unload_tau_s", c.rest_unload_tau},
              {"force_deadband", vec(c.force_deadband)},
              {"base_kp", vec(s.tracker.kp)},
              {"max_speed_mps", s.tracker.max_speed},
              {"max_yaw_rate_radps", s.tracker.max_yaw_rate},
              {"tuned_mass_kg", s.tuned_for.mass},
              {"tuned_inertia_kgm2", s.tuned_for.inertia}};
}

struct Checks {
  std::string_view source;
  double positive(const json& v, const char* key) const {
    const double x = v.get<double>();
    if (!(x > 0.0) || !std::isfinite(x)) settings::refuse(source, std::string("controller.") + key, "must be positive");
    return x;
  }
  double non_negative(const json& v, const char* key) const {
    const double x = v.get<double>();
    if (!(x >= 0.0) || !std::isfinite(x)) settings::refuse(source, std::string("controller.") + key, "must not be negative");
    return x;
  }
  Vec3 non_negative_vec(const json& v, const char* key) const {
    const Vec3 x = to_vec(v);
    if (!(x.minCoeff() >= 0.0)) settings::refuse(source, std::string("controller.") + key, "must not be negative");
    return x;
  }
  Mat3 spd(const json& v, const char* key) const {
    const Mat3 m = to_mat(v);
    if (!isSymmetricPositiveDefinite(m))
      settings::refuse(source, std::string("controller.") + key, "must be symmetric positive definite");
    return m;
  }
};

}  // namespace

std::string control_settings_json(const ControlSettings& s) { return settings_value(s).dump(); }

ControlSettings read_control_settings(std::string_view text, std::string_view source, double dt) {
  const json j = json::parse(settings::overlay(control_settings_json(default_control_settings()), text, source, "controller"));
  const Checks check{source};
  ControlSettings s = default_control_settings();
  ControllerParams& c = s.controller;
  c.impedance.M = check.spd(j["M"], "M");
  c.impedance.D = check.spd(j["D"], "D");
  c.impedance.K = check.spd(j["K"], "K");
  c.estimator.a = check.positive(j["a"], "a");
  c.estimator.b = check.positive(j["b"], "b");
  c.dt = dt;
  c.improved_tau = check.positive(j["improved_tau_s"], "improved_tau_s");
  c.improved_min_speed = check.non_negative(j["improved_min_speed_mps"], "improved_min_speed_mps");
  c.rest_settle_time = check.non_negative(j["rest_settle_s"], "rest_settle_s");
  c.rest_unload_tau = check.positive(j["rest_unload_tau_s"], "rest_unload_tau_s");
  c.force_deadband = check.non_negative_vec(j["force_deadband"], "force_deadband");
  s.tracker.kp = check.non_negative_vec(j["base_kp"], "base_kp");
  s.tracker.max_speed = check.positive(j["max_speed_mps"], "max_speed_mps");
  s.tracker.max_yaw_rate = check.positive(j["max_yaw_rate_radps"], "max_yaw_rate_radps");
  s.tuned_for.mass = check.positive(j["tuned_mass_kg"], "tuned_mass_kg");
  s.tuned_for.inertia = check.positive(j["tuned_inertia_kgm2"], "tuned_inertia_kgm2");
  return s;
}

Compensation parse_compensation(std::string_view s) {
  if (s == "off") return Compensation::kOff;
  if (s == "on") return Compensation::kOn;
  if (s == "improved") return Compensation::kImproved;
  if (s == "paper-sign") return Compensation::kPaperSign;
  throw std::invalid_argument("unknown compensation mode '" + std::string(s) + "' (off, on, improved, paper-sign)");
}

std::string_view compensation_name(Compensation m) noexcept {
  switch (m) {
    case Compensation::kOff: return "off";
    case Compensation::kOn: return "on";
    case Compensation::kImproved: return "improved";
    case Compensation::kPaperSign: return "paper-sign";
  }
  return "?";
}

}  // namespace icart::control
