#include "icart/experiment/config.hpp"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace icart::experiment {

using control::Mat3;
using control::Vec2;
using control::Vec3;
using nlohmann::json;

ExperimentConfig defaultConfig() {
  ExperimentConfig c;
  c.controller.impedance.M = Vec3(40.0, 40.0, 10.0).asDiagonal();
  // Yaw 1600 N m/rad (damping 253, the same damping ratio as 1000 / 200):
  // in the garage a robot pulls the car along its length from 1.475 m to its
  // side, so its own pull is a moment at the car centre (100 N: 148 N m);
  // at 1000 each robot's yaw gave way to it, the two robots turned against
  // the car and each other at the start of a transport and touched it (4 of
  // 12 docked starts in GarageExecutor's probe), or the pair went unstable.
  // 1500-1750 gave no contact in 12 of 12; 2000 and above lost the follower
  // on a 3 m arc (tracking error limit), 6000 touched in every start.
  c.controller.impedance.D = Vec3(566.0, 566.0, 253.0).asDiagonal();
  c.controller.impedance.K = Vec3(2000.0, 2000.0, 1600.0).asDiagonal();
  c.controller.estimator = {2.0, 2.0};  // see EstimatorGains
  c.controller.dt = 1.0 / c.control_rate;
  c.controller.improved_tau = 2.0;
  c.controller.improved_min_speed = 0.005;
  c.controller.force_deadband = Vec3(1.5, 1.5, 0.6);
  c.rig.assembly.mass = c.car_mass + 2.0 * c.lifter_mass;
  c.rig.initial_steer = 1.5707963267948966;
  c.rig.noise.force = 0.5;
  c.rig.noise.moment = 0.2;
  return c;
}

namespace {

json vec(const Vec3& v) { return json::array({v.x(), v.y(), v.z()}); }
json vec2(const Vec2& v) { return json::array({v.x(), v.y()}); }
json mat(const Mat3& m) {
  json a = json::array();
  for (int r = 0; r < 3; ++r) a.push_back(json::array({m(r, 0), m(r, 1), m(r, 2)}));
  return a;
}

Vec3 toVec(const json& j) { return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()}; }
Vec2 toVec2(const json& j) { return {j[0].get<double>(), j[1].get<double>()}; }
Mat3 toMat(const json& j) {
  Mat3 m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = j[static_cast<std::size_t>(r)][static_cast<std::size_t>(c)].get<double>();
  return m;
}

json toJsonValue(const ExperimentConfig& c) {
  const auto& a = c.rig.assembly;
  const auto& n = c.rig.noise;
  const auto& l = c.rig.limits;
  return json{
      {"run",
       {{"move", vec(c.move)},
        {"move_time_s", c.move_time},
        {"start_time_s", c.start_time},
        {"duration_s", c.duration},
        {"control_rate_hz", c.control_rate},
        {"log_rate_hz", c.log_rate},
        {"middle_window", json::array({c.middle_begin, c.middle_end})},
        {"abort_internal_force_N", c.abort_internal_force},
        {"abort_estimation_error_m", c.abort_estimation_error},
        {"physics_substeps", c.rig.substeps},
        {"seed", c.rig.seed}}},
      {"controller",
       {{"M", mat(c.controller.impedance.M)},
        {"D", mat(c.controller.impedance.D)},
        {"K", mat(c.controller.impedance.K)},
        {"a", c.controller.estimator.a},
        {"b", c.controller.estimator.b},
        {"improved_tau_s", c.controller.improved_tau},
        {"improved_min_speed_mps", c.controller.improved_min_speed},
        {"rest_settle_s", c.controller.rest_settle_time},
        {"rest_unload_tau_s", c.controller.rest_unload_tau},
        {"force_deadband", vec(c.controller.force_deadband)},
        {"base_kp", vec(c.tracker.kp)},
        {"max_speed_mps", c.tracker.max_speed},
        {"max_yaw_rate_radps", c.tracker.max_yaw_rate}}},
      {"link", {{"rate_hz", c.link_rate}, {"latency_ticks", c.link_latency_ticks}}},
      {"car", {{"mass_kg", c.car_mass}}},
      {"assembly",
       {{"lifter_mass_kg", c.lifter_mass},
        {"inertia_kgm2", a.inertia},
        {"rolling_friction_N", a.friction_force},
        {"rolling_moment_Nm", a.friction_torque},
        {"static_factor", a.static_factor},
        {"stick_speed_mps", a.stick_speed},
        {"stick_rate_radps", a.stick_rate}}},
      {"robots",
       {{"leader_anchor", vec(c.rig.anchors[0])},
        {"follower_anchor", vec(c.rig.anchors[1])},
        {"caster_positions", json::array({vec2(c.rig.geometry.positions[0]), vec2(c.rig.geometry.positions[1])})},
        {"wheel_radius_m", c.rig.geometry.wheel_radius},
        {"max_steer_rate_radps", l.max_steer_rate},
        {"max_wheel_accel_radps2", l.max_wheel_accel},
        {"max_wheel_rate_radps", l.max_wheel_rate},
        {"initial_steer_rad", c.rig.initial_steer}}},
      {"coupling", {{"stiffness", vec(c.rig.coupling.stiffness)}, {"damping", vec(c.rig.coupling.damping)}}},
      {"sensors",
       {{"force_noise_N", n.force},
        {"moment_noise_Nm", n.moment},
        {"steer_noise_rad", n.steer},
        {"wheel_rate_noise", n.wheel_rate},
        {"wheel_bias", n.wheel_bias}}}};
}

std::string typeName(const json& j) {
  if (j.is_number_integer()) return "an integer";
  if (j.is_number()) return "a number";
  if (j.is_array()) return "an array of " + std::to_string(j.size());
  if (j.is_object()) return "an object";
  if (j.is_string()) return "a string";
  if (j.is_boolean()) return "a boolean";
  return "null";
}

bool isMatrixKey(const std::string& path) {
  return path == "controller.M" || path == "controller.D" || path == "controller.K";
}

// Overlays `user` on `base` (the defaults), refusing keys and types the
// defaults do not have. Matrices may also be given as their diagonal.
void merge(json& base, const json& user, const std::string& path, const std::string& source) {
  auto fail = [&](const std::string& key, const std::string& what) {
    throw ConfigError(source + ": '" + key + "' " + what);
  };
  if (!user.is_object()) fail(path.empty() ? "(top level)" : path, "must be an object");
  for (const auto& [key, value] : user.items()) {
    const std::string full = path.empty() ? key : path + "." + key;
    if (!base.contains(key)) fail(full, "is not a known key");
    json& def = base[key];
    if (def.is_object()) {
      merge(def, value, full, source);
      continue;
    }
    if (isMatrixKey(full) && value.is_array() && value.size() == 3 && value[0].is_number()) {
      for (const auto& v : value)
        if (!v.is_number()) fail(full, "must be a 3x3 matrix or its diagonal of 3 numbers");
      def = mat(toVec(value).asDiagonal());
      continue;
    }
    if (def.is_array()) {
      if (!value.is_array() || value.size() != def.size())
        fail(full, "must be an array of " + std::to_string(def.size()) + ", not " + typeName(value));
      for (std::size_t i = 0; i < def.size(); ++i) {
        if (def[i].is_array()) {
          if (!value[i].is_array() || value[i].size() != def[i].size())
            fail(full, "must be an array of " + std::to_string(def.size()) + " arrays of " +
                           std::to_string(def[i].size()) + " numbers");
          for (const auto& v : value[i])
            if (!v.is_number()) fail(full, "must contain numbers only");
        } else if (!value[i].is_number()) {
          fail(full, "must contain numbers only");
        }
      }
      def = value;
      continue;
    }
    if (def.is_number_integer() || def.is_number_unsigned()) {
      if (!value.is_number_integer() && !value.is_number_unsigned()) fail(full, "must be an integer, not " + typeName(value));
      def = value;
      continue;
    }
    if (def.is_number()) {
      if (!value.is_number()) fail(full, "must be a number, not " + typeName(value));
      def = value;
      continue;
    }
    fail(full, "has an unsupported type");
  }
}

ExperimentConfig fromJsonValue(const json& j, const std::string& source) {
  auto fail = [&](const std::string& key, const std::string& what) {
    throw ConfigError(source + ": '" + key + "' " + what);
  };
  auto positive = [&](double v, const char* key) {
    if (!(v > 0.0) || !std::isfinite(v)) fail(key, "must be positive");
    return v;
  };
  auto nonneg = [&](double v, const char* key) {
    if (!(v >= 0.0) || !std::isfinite(v)) fail(key, "must not be negative");
    return v;
  };
  ExperimentConfig c = defaultConfig();
  const json& run = j["run"];
  c.move = toVec(run["move"]);
  c.move_time = positive(run["move_time_s"], "run.move_time_s");
  c.start_time = nonneg(run["start_time_s"], "run.start_time_s");
  c.duration = positive(run["duration_s"], "run.duration_s");
  if (c.duration < c.start_time + c.move_time) fail("run.duration_s", "must cover start_time_s + move_time_s");
  c.control_rate = positive(run["control_rate_hz"], "run.control_rate_hz");
  c.log_rate = positive(run["log_rate_hz"], "run.log_rate_hz");
  c.middle_begin = run["middle_window"][0];
  c.middle_end = run["middle_window"][1];
  if (!(c.middle_begin >= 0.0 && c.middle_begin < c.middle_end && c.middle_end <= 1.0))
    fail("run.middle_window", "must be [begin, end] with 0 <= begin < end <= 1");
  c.abort_internal_force = positive(run["abort_internal_force_N"], "run.abort_internal_force_N");
  c.abort_estimation_error = positive(run["abort_estimation_error_m"], "run.abort_estimation_error_m");
  c.rig.substeps = run["physics_substeps"];
  if (c.rig.substeps < 1 || c.rig.substeps > 100) fail("run.physics_substeps", "must be between 1 and 100");
  if (run["seed"].is_number_integer() && run["seed"].get<long long>() < 0) fail("run.seed", "must not be negative");
  c.rig.seed = run["seed"].get<std::uint64_t>();

  const json& ctl = j["controller"];
  c.controller.impedance.M = toMat(ctl["M"]);
  c.controller.impedance.D = toMat(ctl["D"]);
  c.controller.impedance.K = toMat(ctl["K"]);
  for (const char* k : {"M", "D", "K"}) {
    if (!control::isSymmetricPositiveDefinite(toMat(ctl[k])))
      fail(std::string("controller.") + k, "must be symmetric positive definite");
  }
  c.controller.estimator.a = positive(ctl["a"], "controller.a");
  c.controller.estimator.b = positive(ctl["b"], "controller.b");
  c.controller.improved_tau = positive(ctl["improved_tau_s"], "controller.improved_tau_s");
  c.controller.dt = 1.0 / c.control_rate;
  c.controller.force_deadband = toVec(ctl["force_deadband"]);
  c.controller.improved_min_speed = nonneg(ctl["improved_min_speed_mps"], "controller.improved_min_speed_mps");
  c.controller.rest_settle_time = nonneg(ctl["rest_settle_s"], "controller.rest_settle_s");
  c.controller.rest_unload_tau = positive(ctl["rest_unload_tau_s"], "controller.rest_unload_tau_s");
  if (c.controller.force_deadband.minCoeff() < 0.0) fail("controller.force_deadband", "must not be negative");
  c.tracker.kp = toVec(ctl["base_kp"]);
  if (c.tracker.kp.minCoeff() < 0.0) fail("controller.base_kp", "must not be negative");
  c.tracker.max_speed = positive(ctl["max_speed_mps"], "controller.max_speed_mps");
  c.tracker.max_yaw_rate = positive(ctl["max_yaw_rate_radps"], "controller.max_yaw_rate_radps");

  c.link_rate = positive(j["link"]["rate_hz"], "link.rate_hz");
  if (c.link_rate > c.control_rate) fail("link.rate_hz", "must not exceed run.control_rate_hz");
  c.link_latency_ticks = j["link"]["latency_ticks"];
  if (c.link_latency_ticks < 0 || c.link_latency_ticks > 10000) fail("link.latency_ticks", "must be between 0 and 10000");

  c.car_mass = positive(j["car"]["mass_kg"], "car.mass_kg");
  const json& as = j["assembly"];
  c.lifter_mass = nonneg(as["lifter_mass_kg"], "assembly.lifter_mass_kg");
  c.rig.assembly.mass = c.car_mass + 2.0 * c.lifter_mass;
  c.rig.assembly.inertia = positive(as["inertia_kgm2"], "assembly.inertia_kgm2");
  c.rig.assembly.friction_force = nonneg(as["rolling_friction_N"], "assembly.rolling_friction_N");
  c.rig.assembly.friction_torque = nonneg(as["rolling_moment_Nm"], "assembly.rolling_moment_Nm");
  c.rig.assembly.static_factor = as["static_factor"];
  if (!(c.rig.assembly.static_factor >= 1.0)) fail("assembly.static_factor", "must be at least 1");
  c.rig.assembly.stick_speed = positive(as["stick_speed_mps"], "assembly.stick_speed_mps");
  c.rig.assembly.stick_rate = positive(as["stick_rate_radps"], "assembly.stick_rate_radps");

  const json& rb = j["robots"];
  c.rig.anchors[0] = toVec(rb["leader_anchor"]);
  c.rig.anchors[1] = toVec(rb["follower_anchor"]);
  if ((c.rig.anchors[0] - c.rig.anchors[1]).head<2>().norm() < 0.1)
    fail("robots.follower_anchor", "must be at least 0.1 m from robots.leader_anchor");
  c.rig.geometry.positions[0] = toVec2(rb["caster_positions"][0]);
  c.rig.geometry.positions[1] = toVec2(rb["caster_positions"][1]);
  if ((c.rig.geometry.positions[0] - c.rig.geometry.positions[1]).norm() < 0.05)
    fail("robots.caster_positions", "the two casters must be apart");
  c.rig.geometry.wheel_radius = positive(rb["wheel_radius_m"], "robots.wheel_radius_m");
  c.rig.limits.max_steer_rate = positive(rb["max_steer_rate_radps"], "robots.max_steer_rate_radps");
  c.rig.limits.max_wheel_accel = positive(rb["max_wheel_accel_radps2"], "robots.max_wheel_accel_radps2");
  c.rig.limits.max_wheel_rate = positive(rb["max_wheel_rate_radps"], "robots.max_wheel_rate_radps");
  c.rig.initial_steer = rb["initial_steer_rad"];

  c.rig.coupling.stiffness = toVec(j["coupling"]["stiffness"]);
  c.rig.coupling.damping = toVec(j["coupling"]["damping"]);
  if (!(c.rig.coupling.stiffness.minCoeff() > 0.0)) fail("coupling.stiffness", "must be positive");
  if (!(c.rig.coupling.damping.minCoeff() >= 0.0)) fail("coupling.damping", "must not be negative");

  const json& sn = j["sensors"];
  c.rig.noise.force = nonneg(sn["force_noise_N"], "sensors.force_noise_N");
  c.rig.noise.moment = nonneg(sn["moment_noise_Nm"], "sensors.moment_noise_Nm");
  c.rig.noise.steer = nonneg(sn["steer_noise_rad"], "sensors.steer_noise_rad");
  c.rig.noise.wheel_rate = nonneg(sn["wheel_rate_noise"], "sensors.wheel_rate_noise");
  c.rig.noise.wheel_bias = sn["wheel_bias"];
  return c;
}

}  // namespace

ExperimentConfig parseConfig(const std::string& text, const std::string& source) {
  json user;
  try {
    user = json::parse(text);
  } catch (const json::parse_error& e) {
    throw ConfigError(source + ": not valid JSON: " + e.what());
  }
  json merged = toJsonValue(defaultConfig());
  merge(merged, user, "", source);
  return fromJsonValue(merged, source);
}

ExperimentConfig loadConfig(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot be read");
  std::stringstream ss;
  ss << in.rdbuf();
  return parseConfig(ss.str(), path);
}

std::string toJson(const ExperimentConfig& c) { return toJsonValue(c).dump(2); }

}  // namespace icart::experiment
