#include "icart/experiment/config.hpp"

#include "icart/control/settings.hpp"
#include "icart/sim/rig_config.hpp"

#include <cmath>
#include <nlohmann/json.hpp>

namespace icart::experiment {

using control::Vec3;
using nlohmann::json;

namespace {

/// The keys of "run" that are the simulator's (sim::rig_config_json).
constexpr const char* kRigRunKeys[] = {"control_rate_hz", "duration_s", "physics_substeps", "seed"};

json vec(const Vec3& v) { return json::array({v.x(), v.y(), v.z()}); }
Vec3 to_vec(const json& j) { return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()}; }

}  // namespace

sim::RigConfig rig_config(const ExperimentConfig& c) {
  sim::RigConfig r;
  r.rig = c.rig;
  r.car_mass = c.car_mass;
  r.lifter_mass = c.lifter_mass;
  r.control_rate = c.control_rate;
  r.duration = c.duration;
  return r;
}

robot_agent::AgentConfig agent_config(const ExperimentConfig& c) {
  robot_agent::AgentConfig a;
  a.control = {c.controller, c.tracker, c.tuned_for};
  a.control_rate = c.control_rate;
  a.geometry = c.rig.geometry;
  a.lifter_mass_kg = c.lifter_mass;
  a.coupling_stiffness = c.rig.coupling.stiffness;
  a.max_internal_force = c.abort_internal_force;
  a.link_rate = c.link_rate;
  a.rig_anchors = c.rig.anchors;
  a.rig_move = c.move;
  a.rig_move_time = c.move_time;
  a.rig_start_time = c.start_time;
  return a;
}

namespace {

control::ControlSettings control_part(const ExperimentConfig& c) { return {c.controller, c.tracker, c.tuned_for}; }

json to_json_value(const ExperimentConfig& c) {
  json j = json::parse(sim::rig_config_json(rig_config(c)));
  j["controller"] = json::parse(control::control_settings_json(control_part(c)));
  json& run = j["run"];
  run["move"] = vec(c.move);
  run["move_time_s"] = c.move_time;
  run["start_time_s"] = c.start_time;
  run["log_rate_hz"] = c.log_rate;
  run["middle_window"] = json::array({c.middle_begin, c.middle_end});
  run["abort_internal_force_N"] = c.abort_internal_force;
  run["abort_estimation_error_m"] = c.abort_estimation_error;
  j["link"] = {{"rate_hz", c.link_rate}, {"latency_ticks", c.link_latency_ticks}};
  return j;
}

// The rig's sections of a merged document, with only the rig's run keys.
std::string rig_sections(const json& merged) {
  json rig = merged;
  rig.erase("controller");
  rig.erase("link");
  json run = json::object();
  for (const char* k : kRigRunKeys) run[k] = merged["run"][k];
  rig["run"] = run;
  return rig.dump();
}

struct RunReader {
  const json& run;
  std::string_view source;
  [[noreturn]] void fail(const char* key, const char* what) const {
    settings::refuse(source, std::string("run.") + key, what);
  }
  double positive(const char* key) const {
    const double v = run[key].get<double>();
    if (!(v > 0.0) || !std::isfinite(v)) fail(key, "must be positive");
    return v;
  }
  double non_negative(const char* key) const {
    const double v = run[key].get<double>();
    if (!(v >= 0.0) || !std::isfinite(v)) fail(key, "must not be negative");
    return v;
  }
};

void read_run(const json& run, std::string_view source, ExperimentConfig& c) {
  const RunReader r{run, source};
  c.move = to_vec(run["move"]);
  c.move_time = r.positive("move_time_s");
  c.start_time = r.non_negative("start_time_s");
  if (c.duration < c.start_time + c.move_time) r.fail("duration_s", "must cover start_time_s + move_time_s");
  c.log_rate = r.positive("log_rate_hz");
  c.middle_begin = run["middle_window"][0].get<double>();
  c.middle_end = run["middle_window"][1].get<double>();
  if (!(c.middle_begin >= 0.0 && c.middle_begin < c.middle_end && c.middle_end <= 1.0))
    r.fail("middle_window", "must be [begin, end] with 0 <= begin < end <= 1");
  c.abort_internal_force = r.positive("abort_internal_force_N");
  c.abort_estimation_error = r.positive("abort_estimation_error_m");
}

void read_link(const json& link, std::string_view source, ExperimentConfig& c) {
  c.link_rate = link["rate_hz"].get<double>();
  if (!(c.link_rate > 0.0) || !std::isfinite(c.link_rate)) settings::refuse(source, "link.rate_hz", "must be positive");
  if (c.link_rate > c.control_rate) settings::refuse(source, "link.rate_hz", "must not exceed run.control_rate_hz");
  c.link_latency_ticks = link["latency_ticks"].get<int>();
  if (c.link_latency_ticks < 0 || c.link_latency_ticks > 10000)
    settings::refuse(source, "link.latency_ticks", "must be between 0 and 10000");
}

}  // namespace

ExperimentConfig defaultConfig() {
  ExperimentConfig c;
  const sim::RigConfig rig = sim::default_rig_config();
  c.rig = rig.rig;
  c.car_mass = rig.car_mass;
  c.lifter_mass = rig.lifter_mass;
  c.control_rate = rig.control_rate;
  c.duration = rig.duration;
  const control::ControlSettings ctl = control::default_control_settings();
  c.controller = ctl.controller;
  c.controller.dt = 1.0 / c.control_rate;
  c.tracker = ctl.tracker;
  c.tuned_for = ctl.tuned_for;
  return c;
}

ExperimentConfig parseConfig(const std::string& text, const std::string& source) {
  const json merged = json::parse(settings::overlay(to_json_value(defaultConfig()).dump(), text, source));
  ExperimentConfig c = defaultConfig();
  const sim::RigConfig rig = sim::read_rig_config(rig_sections(merged), source);
  c.rig = rig.rig;
  c.car_mass = rig.car_mass;
  c.lifter_mass = rig.lifter_mass;
  c.control_rate = rig.control_rate;
  c.duration = rig.duration;
  const control::ControlSettings ctl =
      control::read_control_settings(merged["controller"].dump(), source, 1.0 / c.control_rate);
  c.controller = ctl.controller;
  c.tracker = ctl.tracker;
  c.tuned_for = ctl.tuned_for;
  read_run(merged["run"], source, c);
  read_link(merged["link"], source, c);
  return c;
}

ExperimentConfig loadConfig(const std::string& path) { return parseConfig(settings::read_text_file(path), path); }

std::string toJson(const ExperimentConfig& c) { return to_json_value(c).dump(2); }

}  // namespace icart::experiment
