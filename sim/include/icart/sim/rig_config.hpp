#pragma once
/// @file The paper's rig as icart-sim --config reads it: the carried
/// assembly, the robots' casters and anchors, the couplings, the sensors,
/// and the run's clock (docs/experiment-config.md, the sections icart-sim
/// reads). Not real-time code.
#include "icart/sim/rig.hpp"

#include <string>
#include <string_view>

namespace icart::sim {

struct RigConfig {
  RigParams rig;               ///< rig.assembly.mass is car_mass + 2 lifter_mass
  double car_mass = 86.0;      ///< [kg]
  double lifter_mass = 30.0;   ///< each [kg]
  double control_rate = 1000.0;  ///< [Hz]
  double duration = 30.0;        ///< whole run [s]
};

/// The documented defaults (the paper's cart on our rig).
RigConfig default_rig_config();

/// Sections "run" (control_rate_hz, duration_s, physics_substeps, seed),
/// "car", "assembly", "robots", "coupling" and "sensors", as one JSON object.
std::string rig_config_json(const RigConfig& c);

/// Reads those sections over the defaults; settings::SettingsError names the
/// key of a refusal (an unknown key, a wrong type, a value out of range).
RigConfig read_rig_config(std::string_view json, std::string_view source);

}  // namespace icart::sim
