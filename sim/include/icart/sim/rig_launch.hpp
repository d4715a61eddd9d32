#pragma once
/// @file Starts the rig simulator and two agents as real processes on
/// loopback (icart-sim, then the follower, then the leader pointed at the
/// follower's link port), waits for the run to end and collects what each
/// printed. Every process started is killed and reaped before returning.
#include <string>
#include <vector>

namespace icart::sim {

struct RigLaunch {
  std::string bin_dir;      ///< holds icart-sim and icart-agent
  std::string work_dir;     ///< sim.log and the processes' stderr go here (must exist)
  std::string sim_config_path;    ///< icart-sim --config (empty: its defaults)
  std::string agent_config_path;  ///< both icart-agent --config (empty: their defaults)
  std::string compensation = "on";
  bool lockstep = true;
  std::vector<std::string> sim_args, leader_args, follower_args;  ///< extra options
  int timeout_ms = 120000;  ///< wall-clock bound on the whole run
};

struct RigLaunchResult {
  std::string sim_report;  ///< icart-sim's final JSON line ("event":"end"), empty if none
  std::vector<std::string> sim_lines, leader_lines, follower_lines;
  int sim_rc = -1, leader_rc = -1, follower_rc = -1;
  double wall_s = 0.0;     ///< from the agents' start to the simulator's exit
  std::string log_path;    ///< the simulator's per-tick log
};

/// Throws std::runtime_error if a process cannot be started or does not
/// announce its port.
RigLaunchResult launchRig(const RigLaunch& launch);

}  // namespace icart::sim
