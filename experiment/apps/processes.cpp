#include "processes.hpp"

#include "icart/sim/hw_protocol.hpp"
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
  // Mirrors experiment::run() in experiment/src/experiment.cpp.
  const double dt = 1.0 / cfg.control_rate;
  const Vec3 start = Vec3::Zero();
  const Vec3 goal = start + cfg.move;
  const Vec3 dir3 = cfg.move.norm() > 0 ? Vec3(cfg.move / cfg.move.norm()) : Vec3(0, 1, 0);
  const Vec2 dir = dir3.head<2>().norm() > 0 ? Vec2(dir3.head<2>().normalized()) : Vec2(0, 1);
  auto along = [&](const Vec3& v) { return v.head<2>().dot(dir); };
  const long n_ticks = std::lround(cfg.duration / dt);

  Summary s;
  s.mode = modeName(mode);
  s.friction_N = cfg.rig.assembly.friction_force;
  {
    const Eigen::Matrix2d kxy = cfg.controller.impedance.K.block<2, 2>(0, 0);
    const Vec2 k = kxy.inverse() * (cfg.rig.assembly.friction_force * dir);
    s.compliance_shortfall_mm = 1000.0 * k.dot(dir);
  }
  const double t_mid0 = cfg.start_time + cfg.middle_begin * cfg.move_time;
  const double t_mid1 = cfg.start_time + cfg.middle_end * cfg.move_time;
  double sum_fl = 0.0, sum_ff = 0.0, sum_shift = 0.0;
  long n_mid = 0;
  long k = 0;
  Vec3 x = final_car;
  const sim::RigLogRecord* last = nullptr;
  for (const auto& r : log) {
    if (static_cast<long>(r.tick) > n_ticks) break;
    k = static_cast<long>(r.tick);
    last = &r;
    const double t = r.t;
    const Vec3 wl = v3(r.wrench[0]), wf = v3(r.wrench[1]);
    const Vec3 ref = v3(r.estimate[0]), xef = v3(r.estimate[1]);
    const double est_err = std::abs(along(ref - xef));
    const double internal = 0.5 * (wl.head<2>() - wf.head<2>()).norm();
    s.max_estimation_error_mm = std::max(s.max_estimation_error_mm, 1000.0 * est_err);
    s.max_internal_force_N = std::max(s.max_internal_force_N, internal);
    if (t >= t_mid0 && t <= t_mid1) {
      sum_fl += along(wl);
      sum_ff += along(wf);
      sum_shift += std::abs(along(v3(r.aux[0])));
      ++n_mid;
    }
    const bool agent_stop = r.cause[0] != 0 || r.cause[1] != 0 || !r.alive[0] || !r.alive[1];
    const bool limit = internal > cfg.abort_internal_force || est_err > cfg.abort_estimation_error || !v3(r.car).allFinite();
    if (s.converged && (limit || agent_stop)) {
      s.converged = false;
      if (limit) s.abort_reason = internal > cfg.abort_internal_force ? "internal force limit" : "estimation error limit";
      else if (!r.alive[0] || !r.alive[1]) s.abort_reason = std::string(!r.alive[0] ? "leader" : "follower") + " lost";
      else {
        const int i = r.cause[0] != 0 ? 0 : 1;
        s.abort_reason = std::string(i == 0 ? "leader" : "follower") + " stopped: " +
                         std::string(sim::hw::toString(static_cast<sim::hw::StopCause>(r.cause[i])));
      }
      s.abort_time = t;
      x = v3(r.car);
      break;
    }
  }
  if (!last) throw std::runtime_error("the simulator's log is empty");
  s.final_pose = x;
  s.shortfall_mm = 1000.0 * (cfg.move.head<2>().norm() - along(x - start));
  s.final_error_mm = 1000.0 * std::abs(along(goal - x));
  s.final_estimation_error_mm = 1000.0 * std::abs(along(v3(last->estimate[0]) - v3(last->estimate[1])));
  s.reference_shift_mm = n_mid ? 1000.0 * sum_shift / static_cast<double>(n_mid) : 0.0;
  s.leader_force_N = n_mid ? sum_fl / static_cast<double>(n_mid) : 0.0;
  s.follower_force_N = n_mid ? sum_ff / static_cast<double>(n_mid) : 0.0;
  s.sim_time_s = static_cast<double>(std::min(k, n_ticks)) * dt;
  return s;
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
  const std::string config_path = dir + "/config.json";
  std::ofstream(config_path) << toJson(cfg);

  sim::RigLaunch l;
  l.bin_dir = o.bin_dir;
  l.work_dir = dir;
  l.config_path = config_path;
  l.compensation = mode == control::Compensation::kPaperSign ? "paper-sign" : modeName(mode);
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
