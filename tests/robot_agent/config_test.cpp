// The agent's own configuration file.
#include "icart/robot_agent/config.hpp"
#include "icart/settings/strict_json.hpp"

#include <gtest/gtest.h>

using namespace icart::robot_agent;

namespace {

std::string refusal(const std::string& json) {
  try {
    read_agent_config(json, "agent.json");
  } catch (const icart::settings::SettingsError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(AgentConfig, KeysLeftOutKeepTheirDefaults) {
  const AgentConfig c = read_agent_config(R"({"robot": {"control_rate_hz": 500}, "controller": {"a": 3}})", "agent.json");
  EXPECT_EQ(c.control_rate, 500.0);
  EXPECT_EQ(c.control.controller.dt, 1.0 / 500.0);
  EXPECT_EQ(c.control.controller.estimator.a, 3.0);
  EXPECT_EQ(c.link_rate, default_agent_config().link_rate);
  const AgentParams p = agent_params(c);
  EXPECT_EQ(p.controller.dt, 1.0 / 500.0);
  EXPECT_EQ(p.safety.max_force, c.max_internal_force);
  EXPECT_EQ(p.tuned_load.mass, c.control.tuned_for.mass);
}

TEST(AgentConfig, RefusalsNameTheKey) {
  EXPECT_EQ(refusal(R"({"robot": {"wheel_radius_m": 0}})"), "agent.json: 'robot.wheel_radius_m' must be positive");
  EXPECT_EQ(refusal(R"({"robot": {"caster_positions": [[0, 0], [0, 0]]}})"),
            "agent.json: 'robot.caster_positions' the two casters must be apart");
  EXPECT_EQ(refusal(R"({"link": {"rate_hz": 2000}})"), "agent.json: 'link.rate_hz' must not exceed robot.control_rate_hz");
  EXPECT_EQ(refusal(R"({"rig": {"follower_anchor": [0, 0.8, 0]}})"),
            "agent.json: 'rig.follower_anchor' must be at least 0.1 m from rig.leader_anchor");
  EXPECT_EQ(refusal(R"({"controller": {"b": 0}})"), "agent.json: 'controller.b' must be positive");
  EXPECT_EQ(refusal(R"({"sensors": {}})"), "agent.json: 'sensors' is not a known key");
}
