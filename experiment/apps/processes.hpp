#pragma once
/// @file `icart-experiment --processes`: the paper's experiment through the
/// real processes (icart-sim and two icart-agent in lockstep on loopback),
/// summarised exactly as the in-process run is (experiment.cpp's figures,
/// computed here from the simulator's per-tick log).
#include "icart/experiment/config.hpp"
#include "icart/experiment/experiment.hpp"
#include "icart/sim/rig_server.hpp"

#include <string>
#include <vector>

namespace icart::experiment::processes {

struct Options {
  std::string bin_dir;   ///< where icart-sim and icart-agent are
  std::string work_dir;  ///< empty: a fresh temporary directory, removed afterwards
  std::vector<std::string> sim_args, leader_args, follower_args;
};

/// Runs the experiment through the processes. The dx_fr link has at least
/// one tick of latency across processes (a datagram sent at tick k is used
/// from tick k + 1), so the run equals the in-process one bit for bit when
/// the config's link.latency_ticks >= 1, and differs by that one tick when
/// it is 0. Throws std::runtime_error if a process fails.
Result run(const ExperimentConfig& cfg, control::Compensation mode, const Options& options, bool keep_log);

/// The in-process Summary's figures from a rig log (same formulas, same
/// order). `final_car` is the car pose after the last step.
Summary summarise(const ExperimentConfig& cfg, control::Compensation mode, const std::vector<sim::RigLogRecord>& log,
                  const control::Vec3& final_car);

}  // namespace icart::experiment::processes
