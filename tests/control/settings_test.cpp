// The controller's settings: their reader and its refusals.
#include "icart/control/settings.hpp"
#include "icart/settings/strict_json.hpp"

#include <gtest/gtest.h>

using namespace icart::control;

namespace {

std::string refusal(const std::string& json) {
  try {
    read_control_settings(json, "c.json", 1e-3);
  } catch (const icart::settings::SettingsError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(ControlSettings, WrittenSettingsReadBackUnchanged) {
  ControlSettings s = default_control_settings();
  s.controller.estimator = {2.8, 4.0};
  s.tuned_for = {1200.0, 900.0};
  const ControlSettings back = read_control_settings(control_settings_json(s), "c.json", 1e-3);
  EXPECT_EQ(control_settings_json(back), control_settings_json(s));
  EXPECT_EQ(back.controller.dt, 1e-3);
}

TEST(ControlSettings, AnEmptySectionIsTheDefaults) {
  EXPECT_EQ(control_settings_json(read_control_settings("{}", "c.json", 1e-3)),
            control_settings_json(default_control_settings()));
}

TEST(ControlSettings, RefusalsNameTheKey) {
  EXPECT_EQ(refusal(R"({"a": 0})"), "c.json: 'controller.a' must be positive");
  EXPECT_EQ(refusal(R"({"b": -2})"), "c.json: 'controller.b' must be positive");
  EXPECT_EQ(refusal(R"({"K": [1, 0, 1]})"), "c.json: 'controller.K' must be symmetric positive definite");
  EXPECT_EQ(refusal(R"({"D": [[1,2,0],[0,1,0],[0,0,1]]})"), "c.json: 'controller.D' must be symmetric positive definite");
  EXPECT_EQ(refusal(R"({"force_deadband": [1, -1, 0]})"), "c.json: 'controller.force_deadband' must not be negative");
  EXPECT_EQ(refusal(R"({"tuned_mass_kg": 0})"), "c.json: 'controller.tuned_mass_kg' must be positive");
  EXPECT_EQ(refusal(R"({"gain": 1})"), "c.json: 'controller.gain' is not a known key");
}

TEST(ControlSettings, CompensationNamesRoundTrip) {
  for (const auto m : {Compensation::kOff, Compensation::kOn, Compensation::kImproved, Compensation::kPaperSign})
    EXPECT_EQ(parse_compensation(compensation_name(m)), m);
  EXPECT_THROW(parse_compensation("better"), std::invalid_argument);
}
