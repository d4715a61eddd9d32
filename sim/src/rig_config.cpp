#include "icart/sim/rig_config.hpp"

#include "icart/settings/strict_json.hpp"

#include <cmath>
#include <nlohmann/json.hpp>

namespace icart::sim {

using nlohmann::json;

RigConfig default_rig_config() {
  RigConfig c;
  c.rig.assembly.mass = c.car_mass + 2.0 * c.lifter_mass;
  c.rig.initial_steer = 1.5707963267948966;
  c.rig.noise.force = 0.5;
  c.rig.noise.moment = 0.2;
  return c;
}

namespace {

json vec(const Vec3& v) { return json::array({v.x(), v.y(), v.z()}); }
json vec2(const Vec2& v) { return json::array({v.x(), v.y()}); }
Vec3 to_vec(const json& j) { return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()}; }
Vec2 to_vec2(const json& j) { return {j[0].get<double>(), j[1].get<double>()}; }

json config_value(const RigConfig& c) {
  const RigParams& r = c.rig;
  const AssemblyParams& a = r.assembly;
  return json{
      {"run",
       {{"control_rate_hz", c.control_rate},
        {"duration_s", c.duration},
        {"physics_substeps", r.substeps},
        {"seed", r.seed}}},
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
       {{"leader_anchor", vec(r.anchors[0])},
        {"follower_anchor", vec(r.anchors[1])},
        {"caster_positions", json::array({vec2(r.geometry.positions[0]), vec2(r.geometry.positions[1])})},
        {"wheel_radius_m", r.geometry.wheel_radius},
        {"max_steer_rate_radps", r.limits.max_steer_rate},
        {"max_wheel_accel_radps2", r.limits.max_wheel_accel},
        {"max_wheel_rate_radps", r.limits.max_wheel_rate},
        {"initial_steer_rad", r.initial_steer}}},
      {"coupling", {{"stiffness", vec(r.coupling.stiffness)}, {"damping", vec(r.coupling.damping)}}},
      {"sensors",
       {{"force_noise_N", r.noise.force},
        {"moment_noise_Nm", r.noise.moment},
        {"steer_noise_rad", r.noise.steer},
        {"wheel_rate_noise", r.noise.wheel_rate},
        {"wheel_bias", r.noise.wheel_bias}}}};
}

struct Reader {
  const json& j;
  std::string_view source;

  const json& at(const char* section, const char* key) const { return j.at(section).at(key); }
  [[noreturn]] void fail(const char* section, const char* key, const char* what) const {
    settings::refuse(source, std::string(section) + "." + key, what);
  }
  double positive(const char* section, const char* key) const {
    const double v = at(section, key).get<double>();
    if (!(v > 0.0) || !std::isfinite(v)) fail(section, key, "must be positive");
    return v;
  }
  double non_negative(const char* section, const char* key) const {
    const double v = at(section, key).get<double>();
    if (!(v >= 0.0) || !std::isfinite(v)) fail(section, key, "must not be negative");
    return v;
  }

  void run(RigConfig& c) const {
    c.control_rate = positive("run", "control_rate_hz");
    c.duration = positive("run", "duration_s");
    c.rig.substeps = at("run", "physics_substeps").get<int>();
    if (c.rig.substeps < 1 || c.rig.substeps > 100) fail("run", "physics_substeps", "must be between 1 and 100");
    const json& seed = at("run", "seed");
    if (seed.is_number_integer() && seed.get<long long>() < 0) fail("run", "seed", "must not be negative");
    c.rig.seed = seed.get<std::uint64_t>();
  }

  void assembly(RigConfig& c) const {
    AssemblyParams& a = c.rig.assembly;
    c.car_mass = positive("car", "mass_kg");
    c.lifter_mass = non_negative("assembly", "lifter_mass_kg");
    a.mass = c.car_mass + 2.0 * c.lifter_mass;
    a.inertia = positive("assembly", "inertia_kgm2");
    a.friction_force = non_negative("assembly", "rolling_friction_N");
    a.friction_torque = non_negative("assembly", "rolling_moment_Nm");
    a.static_factor = at("assembly", "static_factor").get<double>();
    if (!(a.static_factor >= 1.0)) fail("assembly", "static_factor", "must be at least 1");
    a.stick_speed = positive("assembly", "stick_speed_mps");
    a.stick_rate = positive("assembly", "stick_rate_radps");
  }

  void robots(RigConfig& c) const {
    RigParams& r = c.rig;
    r.anchors[0] = to_vec(at("robots", "leader_anchor"));
    r.anchors[1] = to_vec(at("robots", "follower_anchor"));
    if ((r.anchors[0] - r.anchors[1]).head<2>().norm() < 0.1)
      fail("robots", "follower_anchor", "must be at least 0.1 m from robots.leader_anchor");
    r.geometry.positions[0] = to_vec2(at("robots", "caster_positions")[0]);
    r.geometry.positions[1] = to_vec2(at("robots", "caster_positions")[1]);
    if ((r.geometry.positions[0] - r.geometry.positions[1]).norm() < 0.05)
      fail("robots", "caster_positions", "the two casters must be apart");
    r.geometry.wheel_radius = positive("robots", "wheel_radius_m");
    r.limits.max_steer_rate = positive("robots", "max_steer_rate_radps");
    r.limits.max_wheel_accel = positive("robots", "max_wheel_accel_radps2");
    r.limits.max_wheel_rate = positive("robots", "max_wheel_rate_radps");
    r.initial_steer = at("robots", "initial_steer_rad").get<double>();
  }

  void coupling_and_sensors(RigConfig& c) const {
    RigParams& r = c.rig;
    r.coupling.stiffness = to_vec(at("coupling", "stiffness"));
    r.coupling.damping = to_vec(at("coupling", "damping"));
    if (!(r.coupling.stiffness.minCoeff() > 0.0)) fail("coupling", "stiffness", "must be positive");
    if (!(r.coupling.damping.minCoeff() >= 0.0)) fail("coupling", "damping", "must not be negative");
    r.noise.force = non_negative("sensors", "force_noise_N");
    r.noise.moment = non_negative("sensors", "moment_noise_Nm");
    r.noise.steer = non_negative("sensors", "steer_noise_rad");
    r.noise.wheel_rate = non_negative("sensors", "wheel_rate_noise");
    r.noise.wheel_bias = at("sensors", "wheel_bias").get<double>();
  }
};

}  // namespace

std::string rig_config_json(const RigConfig& c) { return config_value(c).dump(); }

RigConfig read_rig_config(std::string_view text, std::string_view source) {
  const json j = json::parse(settings::overlay(rig_config_json(default_rig_config()), text, source));
  RigConfig c = default_rig_config();
  const Reader r{j, source};
  r.run(c);
  r.assembly(c);
  r.robots(c);
  r.coupling_and_sensors(c);
  return c;
}

}  // namespace icart::sim
