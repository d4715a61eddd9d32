#include "icart/robot_agent/config.hpp"

#include "icart/settings/strict_json.hpp"

#include <cmath>
#include <nlohmann/json.hpp>

namespace icart::robot_agent {

using nlohmann::json;

namespace {

json vec(const Vec3& v) { return json::array({v.x(), v.y(), v.z()}); }
json vec2(const control::Vec2& v) { return json::array({v.x(), v.y()}); }
Vec3 to_vec(const json& j) { return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()}; }
control::Vec2 to_vec2(const json& j) { return {j[0].get<double>(), j[1].get<double>()}; }

json config_value(const AgentConfig& c) {
  return json{
      {"controller", json::parse(control::control_settings_json(c.control))},
      {"robot",
       {{"control_rate_hz", c.control_rate},
        {"caster_positions", json::array({vec2(c.geometry.positions[0]), vec2(c.geometry.positions[1])})},
        {"wheel_radius_m", c.geometry.wheel_radius},
        {"lifter_mass_kg", c.lifter_mass_kg},
        {"coupling_stiffness", vec(c.coupling_stiffness)},
        {"max_internal_force_N", c.max_internal_force}}},
      {"link", {{"rate_hz", c.link_rate}}},
      {"localisation",
       {{"use_pose_fix", c.use_pose_fix},
        {"drift_per_m", c.localisation.drift_per_m},
        {"heading_drift_per_m", c.localisation.heading_drift_per_m},
        {"heading_drift_per_rad", c.localisation.heading_drift_per_rad},
        {"floor_m_per_sqrt_s", c.localisation.floor_m_per_sqrt_s},
        {"floor_rad_per_sqrt_s", c.localisation.floor_rad_per_sqrt_s},
        {"fix_noise_m", c.localisation.fix_noise_m},
        {"fix_noise_rad", c.localisation.fix_noise_rad},
        {"initial_sigma_m", c.localisation.initial_sigma_m},
        {"initial_sigma_rad", c.localisation.initial_sigma_rad},
        {"gate_sigmas", c.localisation.gate_sigmas},
        {"blend_s", c.localisation_blend_s}}},
      {"rig",
       {{"leader_anchor", vec(c.rig_anchors[0])},
        {"follower_anchor", vec(c.rig_anchors[1])},
        {"move", vec(c.rig_move)},
        {"move_time_s", c.rig_move_time},
        {"start_time_s", c.rig_start_time}}}};
}

struct Reader {
  const json& j;
  std::string_view source;
  [[noreturn]] void fail(const char* section, const char* key, const char* what) const {
    settings::refuse(source, std::string(section) + "." + key, what);
  }
  double positive(const char* section, const char* key) const {
    const double v = j[section][key].get<double>();
    if (!(v > 0.0) || !std::isfinite(v)) fail(section, key, "must be positive");
    return v;
  }
  double non_negative(const char* section, const char* key) const {
    const double v = j[section][key].get<double>();
    if (!(v >= 0.0) || !std::isfinite(v)) fail(section, key, "must not be negative");
    return v;
  }

  void robot(AgentConfig& c) const {
    c.control_rate = positive("robot", "control_rate_hz");
    const json& casters = j["robot"]["caster_positions"];
    c.geometry.positions = {to_vec2(casters[0]), to_vec2(casters[1])};
    if ((c.geometry.positions[0] - c.geometry.positions[1]).norm() < 0.05)
      fail("robot", "caster_positions", "the two casters must be apart");
    c.geometry.wheel_radius = positive("robot", "wheel_radius_m");
    c.lifter_mass_kg = non_negative("robot", "lifter_mass_kg");
    c.coupling_stiffness = to_vec(j["robot"]["coupling_stiffness"]);
    if (!(c.coupling_stiffness.minCoeff() > 0.0)) fail("robot", "coupling_stiffness", "must be positive");
    c.max_internal_force = positive("robot", "max_internal_force_N");
  }

  void link(AgentConfig& c) const {
    c.link_rate = positive("link", "rate_hz");
    if (c.link_rate > c.control_rate) fail("link", "rate_hz", "must not exceed robot.control_rate_hz");
  }

  void localisation(AgentConfig& c) const {
    const char* s = "localisation";
    c.use_pose_fix = j[s]["use_pose_fix"].get<bool>();
    control::PoseFilterParams& p = c.localisation;
    p.drift_per_m = non_negative(s, "drift_per_m");
    p.heading_drift_per_m = non_negative(s, "heading_drift_per_m");
    p.heading_drift_per_rad = non_negative(s, "heading_drift_per_rad");
    p.floor_m_per_sqrt_s = non_negative(s, "floor_m_per_sqrt_s");
    p.floor_rad_per_sqrt_s = non_negative(s, "floor_rad_per_sqrt_s");
    p.fix_noise_m = positive(s, "fix_noise_m");
    p.fix_noise_rad = positive(s, "fix_noise_rad");
    p.initial_sigma_m = non_negative(s, "initial_sigma_m");
    p.initial_sigma_rad = non_negative(s, "initial_sigma_rad");
    p.gate_sigmas = positive(s, "gate_sigmas");
    c.localisation_blend_s = non_negative(s, "blend_s");
  }

  void rig(AgentConfig& c) const {
    c.rig_anchors = {to_vec(j["rig"]["leader_anchor"]), to_vec(j["rig"]["follower_anchor"])};
    if ((c.rig_anchors[0] - c.rig_anchors[1]).head<2>().norm() < 0.1)
      fail("rig", "follower_anchor", "must be at least 0.1 m from rig.leader_anchor");
    c.rig_move = to_vec(j["rig"]["move"]);
    c.rig_move_time = positive("rig", "move_time_s");
    c.rig_start_time = non_negative("rig", "start_time_s");
  }
};

}  // namespace

AgentConfig default_agent_config() {
  AgentConfig c;
  c.control = control::default_control_settings();
  c.control.controller.dt = 1.0 / c.control_rate;
  return c;
}

std::string agent_config_json(const AgentConfig& c) { return config_value(c).dump(2); }

AgentConfig read_agent_config(std::string_view text, std::string_view source) {
  const json j = json::parse(settings::overlay(config_value(default_agent_config()).dump(), text, source));
  AgentConfig c = default_agent_config();
  const Reader r{j, source};
  r.robot(c);
  c.control = control::read_control_settings(j["controller"].dump(), source, 1.0 / c.control_rate);
  r.link(c);
  r.localisation(c);
  r.rig(c);
  return c;
}

AgentParams agent_params(const AgentConfig& c) {
  AgentParams p;
  p.controller = c.control.controller;
  p.tracker = c.control.tracker;
  p.tuned_load = c.control.tuned_for;
  p.lifter_mass_kg = c.lifter_mass_kg;
  p.geometry = c.geometry;
  p.coupling_stiffness = c.coupling_stiffness;
  p.link_rate = c.link_rate;
  p.safety.max_force = c.max_internal_force;
  p.use_pose_fix = c.use_pose_fix;
  p.localisation = c.localisation;
  p.localisation_blend_s = c.localisation_blend_s;
  return p;
}

}  // namespace icart::robot_agent
