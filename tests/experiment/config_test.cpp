#include "icart/experiment/config.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

using namespace icart::experiment;

namespace {
// The message of the refusal, or "" if accepted.
std::string refusal(const std::string& json) {
  try {
    parseConfig(json, "test.json");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(ExperimentConfig, ShippedFileIsTheDocumentedDefault) {
  std::ifstream in("config/experiment.json");
  ASSERT_TRUE(in) << "run from the source directory";
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_EQ(toJson(parseConfig(ss.str())), toJson(defaultConfig()));
}

TEST(ExperimentConfig, PrintedConfigReadsBackUnchanged) {
  EXPECT_EQ(toJson(parseConfig(toJson(defaultConfig()))), toJson(defaultConfig()));
}

TEST(ExperimentConfig, PartialConfigKeepsOtherDefaults) {
  const ExperimentConfig c = parseConfig(R"({"link": {"rate_hz": 25}, "controller": {"K": [1000, 1000, 500]}})");
  EXPECT_EQ(c.link_rate, 25.0);
  EXPECT_EQ(c.controller.impedance.K(1, 1), 1000.0);
  EXPECT_EQ(c.controller.impedance.K(0, 1), 0.0);
  EXPECT_EQ(c.move_time, defaultConfig().move_time);
}

TEST(ExperimentConfig, RefusalsNameTheKey) {
  EXPECT_NE(refusal(R"({"run": {"move_tme_s": 20}})").find("'run.move_tme_s' is not a known key"), std::string::npos);
  EXPECT_NE(refusal(R"({"bogus": 1})").find("'bogus'"), std::string::npos);
  EXPECT_NE(refusal(R"({"link": {"rate_hz": "fast"}})").find("'link.rate_hz' must be a number"), std::string::npos);
  EXPECT_NE(refusal(R"({"run": {"seed": 1.5}})").find("'run.seed' must be an integer"), std::string::npos);
  EXPECT_NE(refusal(R"({"controller": {"M": [[1,0,0],[0,-1,0],[0,0,1]]}})").find("'controller.M'"), std::string::npos);
  EXPECT_NE(refusal(R"({"controller": {"D": [[1,2,0],[0,1,0],[0,0,1]]}})").find("'controller.D' must be symmetric positive definite"),
            std::string::npos);
  EXPECT_NE(refusal(R"({"controller": {"K": [1, 0, 1]}})").find("'controller.K'"), std::string::npos);
  EXPECT_NE(refusal(R"({"controller": {"a": 0}})").find("'controller.a' must be positive"), std::string::npos);
  EXPECT_NE(refusal(R"({"controller": {"b": -2}})").find("'controller.b' must be positive"), std::string::npos);
  EXPECT_NE(refusal(R"({"controller": {"M": [1, 2]}})").find("'controller.M'"), std::string::npos);
  EXPECT_NE(refusal(R"({"run": {"move": [0, 1]}})").find("'run.move' must be an array of 3"), std::string::npos);
  EXPECT_NE(refusal(R"({"run": 5})").find("'run' must be an object"), std::string::npos);
  EXPECT_NE(refusal("{not json").find("not valid JSON"), std::string::npos);
  EXPECT_NE(refusal(R"({"robots": {"max_steer_rate_radps": 0}})").find("'robots.max_steer_rate_radps'"),
            std::string::npos);
}

// icart-sim and icart-agent started without --config run the experiment's
// defaults: their own defaults are the parts of the experiment's.
TEST(ExperimentConfig, ProcessesDefaultsAreTheExperimentsParts) {
  const ExperimentConfig c = defaultConfig();
  EXPECT_EQ(icart::sim::rig_config_json(rig_config(c)), icart::sim::rig_config_json(icart::sim::default_rig_config()));
  EXPECT_EQ(icart::robot_agent::agent_config_json(agent_config(c)),
            icart::robot_agent::agent_config_json(icart::robot_agent::default_agent_config()));
}

TEST(ExperimentConfig, ProcessesReadTheirPartsBackUnchanged) {
  ExperimentConfig c = parseConfig(R"({"car": {"mass_kg": 1500}, "controller": {"a": 3}, "run": {"move": [0, 2, 0]}})");
  const auto rig = rig_config(c);
  EXPECT_EQ(icart::sim::rig_config_json(icart::sim::read_rig_config(icart::sim::rig_config_json(rig), "sim.json")),
            icart::sim::rig_config_json(rig));
  const auto agent = agent_config(c);
  const auto back = icart::robot_agent::read_agent_config(icart::robot_agent::agent_config_json(agent), "agent.json");
  EXPECT_EQ(icart::robot_agent::agent_config_json(back), icart::robot_agent::agent_config_json(agent));
  EXPECT_EQ(back.control.controller.estimator.a, 3.0);
  EXPECT_EQ(back.rig_move.y(), 2.0);
}
