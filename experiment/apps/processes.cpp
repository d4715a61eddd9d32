#include "processes.hpp"

#include "icart/hw/protocol.hpp"
#include "icart/sim/rig_launch.hpp"

#include <Eigen/LU>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <unistd.h>

namespace icart::experiment::processes {

using control::Vec2;
using control::Vec3;

namespace {
Vec3 v3(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }
}  // namespace

Summary summarise(const ExperimentConfig& cfg, control::Compensation mode, const std::vector<sim::RigLogRecord>& log,
                  const Vec3& final_car) {
  // The same formulas as the in-process run: experiment::SummaryBuilder.
  const long n_ticks = std::lround(cfg.duration * cfg.control_rate);
  SummaryBuilder figures(cfg, mode);
  Vec3 x = final_car;
  long k = 0;
  bool any = false;
  for (const auto& r : log) {
    if (static_cast<long>(r.tick) > n_ticks) break;
    k = static_cast<long>(r.tick);
    any = true;
    if (!figures.add({r.t, v3(r.estimate[0]), v3(r.estimate[1]), v3(r.car), v3(r.wrench[0]), v3(r.wrench[1]),
                      v3(r.aux[0])})) {
      x = v3(r.car);
      break;
    }
    if (r.cause[0] != 0 || r.cause[1] != 0 || !r.alive[0] || !r.alive[1]) {
      std::string why;
      if (!r.alive[0] || !r.alive[1]) {
        why = std::string(!r.alive[0] ? "leader" : "follower") + " lost";
      } else {
        const int i = r.cause[0] != 0 ? 0 : 1;
        why = std::string(i == 0 ? "leader" : "follower") + " stopped: " +
              std::string(hw::stop_cause_name(r.cause[i]));
      }
      figures.abort(r.t, why);
      x = v3(r.car);
      break;
    }
  }
  if (!any) throw std::runtime_error("the simulator's log is empty");
  return figures.finish(x, k);
}

Result run(const ExperimentConfig& cfg_in, control::Compensation mode, const Options& o, bool keep_log) {
  ExperimentConfig cfg = cfg_in;
  const int latency = std::max(1, cfg.link_latency_ticks);
  std::string dir = o.work_dir;
  bool remove_dir = false;
  if (dir.empty()) {
    std::string tmpl = (std::filesystem::temp_directory_path() / "icart-processes-XXXXXX").string();
    if (!::mkdtemp(tmpl.data())) throw std::runtime_error("cannot create a temporary directory");
    dir = tmpl;
    remove_dir = true;
  }
  std::filesystem::create_directories(dir);
  const std::string sim_config = dir + "/sim.json", agent_config_path = dir + "/agent.json";
  std::ofstream(sim_config) << sim::rig_config_json(rig_config(cfg));
  std::ofstream(agent_config_path) << robot_agent::agent_config_json(agent_config(cfg));

  sim::RigLaunch l;
  l.bin_dir = o.bin_dir;
  l.work_dir = dir;
  l.sim_config_path = sim_config;
  l.agent_config_path = agent_config_path;
  l.compensation = std::string(control::compensation_name(mode));
  l.sim_args = o.sim_args;
  l.leader_args = o.leader_args;
  l.follower_args = o.follower_args;
  l.follower_args.insert(l.follower_args.end(), {"--link-latency-ticks", std::to_string(latency)});
  const sim::RigLaunchResult lr = sim::launchRig(l);
  if (lr.sim_rc != 0 || lr.sim_report.empty())
    throw std::runtime_error("icart-sim failed (exit " + std::to_string(lr.sim_rc) + "); see " + dir + "/sim.err");
  const auto rep = nlohmann::json::parse(lr.sim_report);
  const auto fp = rep.at("final_car_pose");
  const Vec3 final_car(fp.at(0).get<double>(), fp.at(1).get<double>(), fp.at(2).get<double>());
  const auto log = sim::readRigLog(lr.log_path);

  Result res;
  res.summary = summarise(cfg, mode, log, final_car);
  res.summary.wall_time_s = lr.wall_s;
  res.summary.real_time_factor = lr.wall_s > 0 ? res.summary.sim_time_s / lr.wall_s : 0.0;
  if (keep_log) {
    const long log_period = std::max(1L, std::lround(cfg.control_rate / cfg.log_rate));
    for (const auto& r : log)
      if (static_cast<long>(r.tick) % log_period == 0)
        res.log.push_back({r.t, v3(r.estimate[0]), v3(r.estimate[1]), v3(r.car), v3(r.wrench[0]), v3(r.wrench[1]),
                           v3(r.aux[1])});
  }
  if (remove_dir) std::filesystem::remove_all(dir);
  return res;
}

}  // namespace icart::experiment::processes
