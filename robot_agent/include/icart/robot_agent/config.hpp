#pragma once
/// @file The agent's own configuration: its controller, its robot (casters,
/// lifters, coupling) and its link, as icart-agent --config reads it
/// (docs/agent.md, "Configuration"). Not real-time code.
#include "icart/control/settings.hpp"
#include "icart/robot_agent/agent.hpp"

#include <array>
#include <string>
#include <string_view>

namespace icart::robot_agent {

struct AgentConfig {
  control::ControlSettings control;  ///< section "controller" (control::read_control_settings)
  // section "robot"
  double control_rate = 1000.0;       ///< [Hz]
  control::CasterGeometry geometry;
  double lifter_mass_kg = 30.0;       ///< each lifter [kg]
  /// The coupling's stiffness, used until the hardware tells its own
  /// (hw::Welcome::coupling_stiffness).
  Vec3 coupling_stiffness{2e4, 2e4, 5e3};
  double max_internal_force = 2000.0;  ///< SafetyLimits::max_force [N]
  // section "link"
  double link_rate = 50.0;  ///< [Hz]
  // section "localisation" (AgentParams::use_pose_fix, localisation, localisation_blend_s)
  bool use_pose_fix = true;
  control::PoseFilterParams localisation;
  double localisation_blend_s = 0.3;
  // section "rig": the paper's rig, where the leader is given a fixed move
  std::array<Vec3, 2> rig_anchors{Vec3(0.0, 0.8, 0.0), Vec3(0.0, -0.8, 0.0)};  ///< robot 0's and 1's, car frame
  Vec3 rig_move{0.0, 1.0, 0.0};  ///< displacement of the car centre [m, m, rad]
  double rig_move_time = 20.0;   ///< [s]
  double rig_start_time = 1.0;   ///< [s]
};

/// The documented defaults (the controller's, the paper's rig).
AgentConfig default_agent_config();

/// The whole configuration as JSON (every key, the format read_agent_config reads).
std::string agent_config_json(const AgentConfig& c);

/// Reads a configuration over the defaults; settings::SettingsError names
/// the key of a refusal.
AgentConfig read_agent_config(std::string_view json, std::string_view source);

/// The agent's parameters for this configuration (role and the options
/// icart-agent takes on its command line left at their defaults).
AgentParams agent_params(const AgentConfig& c);

}  // namespace icart::robot_agent
