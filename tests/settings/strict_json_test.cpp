// The strict reader every configuration file goes through.
#include "icart/settings/strict_json.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

using icart::settings::overlay;
using icart::settings::SettingsError;
using nlohmann::json;

namespace {

const char* kDefaults = R"({"run": {"rate_hz": 50.0, "seed": 1, "move": [0.0, 1.0, 0.0]},
                            "K": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                            "name": "rig", "verbose": false})";

// The message of the refusal, or "" if the file was taken.
std::string refusal(const std::string& user) {
  try {
    overlay(kDefaults, user, "f.json");
  } catch (const SettingsError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(StrictJson, KeysLeftOutKeepTheirDefaults) {
  const json j = json::parse(overlay(kDefaults, R"({"run": {"rate_hz": 25}})", "f.json"));
  EXPECT_EQ(j["run"]["rate_hz"], 25);
  EXPECT_EQ(j["run"]["seed"], 1);
  EXPECT_EQ(j["name"], "rig");
  EXPECT_EQ(j, json::parse(overlay(kDefaults, overlay(kDefaults, R"({"run": {"rate_hz": 25}})", "f.json"), "f.json")));
}

TEST(StrictJson, AMatrixMayBeGivenAsItsDiagonal) {
  const json j = json::parse(overlay(kDefaults, R"({"K": [2, 3, 4]})", "f.json"));
  EXPECT_EQ(j["K"], json::parse("[[2, 0.0, 0.0], [0.0, 3, 0.0], [0.0, 0.0, 4]]"));
}

TEST(StrictJson, RefusalsNameTheFileAndTheKey) {
  EXPECT_EQ(refusal(R"({"run": {"rate_hz": 25}})"), "");
  EXPECT_EQ(refusal(R"({"run": {"rate": 25}})"), "f.json: 'run.rate' is not a known key");
  EXPECT_EQ(refusal(R"({"run": {"rate_hz": "fast"}})"), "f.json: 'run.rate_hz' must be a number, not a string");
  EXPECT_EQ(refusal(R"({"run": {"seed": 1.5}})"), "f.json: 'run.seed' must be an integer, not a number");
  EXPECT_EQ(refusal(R"({"run": {"move": [0, 1]}})"), "f.json: 'run.move' must be an array of 3, not an array of 2");
  EXPECT_EQ(refusal(R"({"run": {"move": [0, "1", 0]}})"), "f.json: 'run.move' must contain numbers only");
  EXPECT_EQ(refusal(R"({"K": [1, "2", 3]})"), "f.json: 'K' must be a 3x3 matrix or its diagonal of 3 numbers");
  EXPECT_EQ(refusal(R"({"run": 5})"), "f.json: 'run' must be an object");
  EXPECT_EQ(refusal(R"([1])"), "f.json: '(top level)' must be an object");
  EXPECT_EQ(refusal(R"({"name": 3})"), "f.json: 'name' must be a string, not an integer");
  EXPECT_EQ(refusal(R"({"verbose": 1})"), "f.json: 'verbose' must be true or false, not an integer");
  EXPECT_NE(refusal("{not json").find("f.json: not valid JSON"), std::string::npos);
}

TEST(StrictJson, APathPrefixesTheKeys) {
  try {
    overlay(R"({"a": 1.0})", R"({"b": 2})", "f.json", "controller");
    FAIL() << "an unknown key was taken";
  } catch (const SettingsError& e) {
    EXPECT_STREQ(e.what(), "f.json: 'controller.b' is not a known key");
  }
}

TEST(StrictJson, AFileThatCannotBeReadIsNamed) {
  EXPECT_THROW(icart::settings::read_text_file("/nonexistent/agent.json"), SettingsError);
}
