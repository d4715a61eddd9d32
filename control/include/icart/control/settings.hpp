#pragma once
/// @file The controller's settings as a configuration file holds them (the
/// "controller" section; docs/experiment-config.md), their documented
/// defaults, and their reader. Reading is not real-time code: it allocates
/// and throws; nothing here runs inside a control step.
#include "icart/control/controllers.hpp"
#include "icart/control/load.hpp"

#include <string>
#include <string_view>

namespace icart::control {

/// Everything a robot's controller is configured with.
struct ControlSettings {
  ControllerParams controller;
  BaseTrackerParams tracker;
  /// The load M, D and K were tuned for (scale_for_load's `tuned_for`).
  Load tuned_for;
};

/// The documented defaults (the paper's gains as we tuned them).
ControlSettings default_control_settings();

/// The "controller" section: a JSON object holding every key.
std::string control_settings_json(const ControlSettings& s);

/// Reads a "controller" section (a JSON object; keys it leaves out keep
/// their defaults). Refusals (settings::SettingsError) name the key, as
/// 'controller.a': an unknown key, a wrong type, an M, D or K that is not
/// symmetric positive definite, a non-positive a, b or time constant. `dt`
/// is the control period the settings are for [s].
ControlSettings read_control_settings(std::string_view json, std::string_view source, double dt);

/// "off", "on", "improved", "paper-sign" (std::invalid_argument otherwise).
Compensation parse_compensation(std::string_view name);
std::string_view compensation_name(Compensation mode) noexcept;

}  // namespace icart::control
