#pragma once
/// @file Configuration of the paper's experiment: every parameter of the
/// rig, the controllers, the link and the run. Defaults are documented in
/// docs/experiment-config.md; config/experiment.json holds the same values.
#include "icart/control/controllers.hpp"
#include "icart/control/load.hpp"
#include "icart/robot_agent/config.hpp"
#include "icart/settings/strict_json.hpp"
#include "icart/sim/rig_config.hpp"

#include <string>

namespace icart::experiment {

/// The whole experiment configuration.
struct ExperimentConfig {
  // run
  control::Vec3 move{0.0, 1.0, 0.0};  ///< displacement of the car centre given to the leader [m, m, rad]
  double move_time = 20.0;            ///< quintic duration [s]
  double start_time = 1.0;            ///< time at rest before the move starts [s]
  double duration = 30.0;             ///< whole run [s]
  double control_rate = 1000.0;       ///< [Hz]
  double log_rate = 100.0;            ///< CSV rows per second [Hz]
  double middle_begin = 0.35;         ///< force averaging window, as fractions of the move
  double middle_end = 0.65;
  /// Safety stop: the run is aborted (reported as not converged) if the
  /// internal force or the estimation error passes these.
  double abort_internal_force = 2000.0;  ///< [N]
  double abort_estimation_error = 0.5;   ///< [m]
  // controller
  control::ControllerParams controller;
  control::BaseTrackerParams tracker;
  control::Load tuned_for;  ///< the load the controller's gains were tuned for
  // link
  double link_rate = 50.0;  ///< leader -> follower dx_fr messages [Hz]
  int link_latency_ticks = 0;  ///< extra delay of each message [control periods]
  // rig
  double car_mass = 86.0;     ///< [kg]
  double lifter_mass = 30.0;  ///< each [kg]
  sim::RigParams rig;
};

/// A refused configuration; what() names the key.
using ConfigError = settings::SettingsError;

/// The documented defaults: the controller's (control::default_control_settings)
/// on the rig's (sim::default_rig_config), and the paper's run.
ExperimentConfig defaultConfig();

/// Parses a JSON configuration. Keys not given keep their defaults. Throws
/// ConfigError naming the key for an unknown key, a wrong type, a
/// non-positive-definite M/D/K, a non-positive a or b, or any other value
/// out of range. `source` names the file in messages. The "controller"
/// section is read by control::read_control_settings, the rig's sections
/// by sim::read_rig_config, the run's own keys and "link" here.
ExperimentConfig parseConfig(const std::string& json_text, const std::string& source = "config");

/// Loads and parses a file (ConfigError if it cannot be read).
ExperimentConfig loadConfig(const std::string& path);

/// The configuration as JSON (every key, the format parseConfig reads).
std::string toJson(const ExperimentConfig& config);

/// What icart-sim is configured with in a run of the experiment as processes.
sim::RigConfig rig_config(const ExperimentConfig& config);
/// What each icart-agent is configured with then.
robot_agent::AgentConfig agent_config(const ExperimentConfig& config);

}  // namespace icart::experiment
