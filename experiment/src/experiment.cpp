#include "icart/experiment/experiment.hpp"

#include "icart/control/caster.hpp"
#include "icart/control/controllers.hpp"
#include "icart/control/quintic.hpp"
#include "icart/control/settings.hpp"
#include "icart/control/robot_frontend.hpp"
#include "icart/sim/rig.hpp"

#include <Eigen/LU>
#include <chrono>
#include <cmath>
#include <deque>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace icart::experiment {

using control::Vec2;
using control::Vec3;

namespace {

Vec3 trueWrenchAtCar(const sim::Rig& rig, int i) {
  const Vec3& pose = rig.base(i).pose();
  const Vec3 w = rig.trueWrench(i);
  const Vec2 fw = control::rotate(pose.z(), w.head<2>());
  return control::shiftWrench(Vec3(fw.x(), fw.y(), w.z()), pose.head<2>(), rig.assembly().pose().head<2>());
}

}  // namespace

Result run(const ExperimentConfig& cfg, control::Compensation mode, bool keep_log) {
  control::ControllerParams cp = cfg.controller;
  cp.mode = mode;
  cp.dt = 1.0 / cfg.control_rate;
  const double dt = cp.dt;
  const control::LeaderController leader(cp);
  const control::FollowerController follower(cp);
  const control::BaseTracker tracker(cfg.tracker);
  const control::CasterKinematics kin(cfg.rig.geometry);

  const Vec3 start = Vec3::Zero();
  const Vec3 goal = start + cfg.move;
  const control::QuinticMove move(start, goal, cfg.move_time, cfg.start_time);
  sim::Rig rig(cfg.rig, start);

  control::RobotFrontEnd io[2] = {{kin, tracker, cfg.rig.anchors[0], cfg.rig.coupling.stiffness},
                                  {kin, tracker, cfg.rig.anchors[1], cfg.rig.coupling.stiffness}};
  io[0].reset(rig.base(0).pose());
  io[1].reset(rig.base(1).pose());
  auto ls = leader.initial(io[0].measure(Vec3::Zero()).control_point);
  auto fs = follower.initial(io[1].measure(Vec3::Zero()).control_point);

  const long n_ticks = std::lround(cfg.duration / dt);
  const long link_period = std::max(1L, std::lround(cfg.control_rate / cfg.link_rate));
  const long log_period = std::max(1L, std::lround(cfg.control_rate / cfg.log_rate));
  struct Message {
    long due;  // delivery tick
    Vec3 dx_fr;
    bool at_rest;
  };
  std::deque<Message> in_flight;
  Vec3 held = Vec3::Zero();
  bool held_rest = true;

  Result res;
  SummaryBuilder figures(cfg, mode);
  if (keep_log) res.log.reserve(static_cast<std::size_t>(n_ticks / log_period + 2));

  const auto wall0 = std::chrono::steady_clock::now();
  long k = 0;
  for (; k <= n_ticks; ++k) {
    const double t = static_cast<double>(k) * dt;
    const auto ref = move.at(t);
    const control::CasterState enc_l = rig.encoders(0);
    const control::CasterState enc_f = rig.encoders(1);
    const auto ml = k > 0 ? io[0].update(enc_l, rig.sensorWrench(0), dt) : io[0].measure(rig.sensorWrench(0));
    const auto mf = k > 0 ? io[1].update(enc_f, rig.sensorWrench(1), dt) : io[1].measure(rig.sensorWrench(1));

    const control::ControlTarget tl = leader.step(ls, ref.pos, ref.vel, ml.control_point, ml.wrench);
    if (k % link_period == 0) in_flight.push_back({k + cfg.link_latency_ticks, ls.dx_fr, ls.reference_at_rest});
    while (!in_flight.empty() && in_flight.front().due <= k) {
      held = in_flight.front().dx_fr;
      held_rest = in_flight.front().at_rest;
      in_flight.pop_front();
    }
    const control::ControlTarget tf = follower.step(fs, held, mf.wrench, held_rest);

    rig.command(0, io[0].command(tl, enc_l));
    rig.command(1, io[1].command(tf, enc_f));

    // Figures, from the truth.
    const Vec3 wl = trueWrenchAtCar(rig, 0), wf = trueWrenchAtCar(rig, 1);
    if (keep_log && k % log_period == 0)
      res.log.push_back({t, ls.reference, fs.est.x_ef, rig.assembly().pose(), wl, wf, held});
    if (!figures.add({t, ls.reference, fs.est.x_ef, rig.assembly().pose(), wl, wf, ls.shift})) break;
    rig.step(dt);
  }
  const auto wall1 = std::chrono::steady_clock::now();

  res.summary = figures.finish(rig.assembly().pose(), k);
  Summary& s = res.summary;
  s.wall_time_s = std::chrono::duration<double>(wall1 - wall0).count();
  s.real_time_factor = s.wall_time_s > 0 ? s.sim_time_s / s.wall_time_s : 0.0;
  return res;
}

SummaryBuilder::SummaryBuilder(const ExperimentConfig& cfg, control::Compensation mode)
    : cfg_(cfg),
      t_mid0_(cfg.start_time + cfg.middle_begin * cfg.move_time),
      t_mid1_(cfg.start_time + cfg.middle_end * cfg.move_time) {
  const Vec3 dir3 = cfg.move.norm() > 0 ? Vec3(cfg.move / cfg.move.norm()) : Vec3(0, 1, 0);
  dir_ = dir3.head<2>().norm() > 0 ? Vec2(dir3.head<2>().normalized()) : Vec2(0, 1);
  s_.mode = std::string(control::compensation_name(mode));
  s_.friction_N = cfg.rig.assembly.friction_force;
  const Eigen::Matrix2d kxy = cfg.controller.impedance.K.block<2, 2>(0, 0);
  const Vec2 k = kxy.inverse() * (cfg.rig.assembly.friction_force * dir_);
  s_.compliance_shortfall_mm = 1000.0 * k.dot(dir_);
}

bool SummaryBuilder::add(const Tick& k) {
  if (!s_.converged) return false;
  last_ = k;
  const double est_err = std::abs(along(k.reference - k.x_ef));
  const double internal = 0.5 * (k.f_l.head<2>() - k.f_f.head<2>()).norm();
  s_.max_estimation_error_mm = std::max(s_.max_estimation_error_mm, 1000.0 * est_err);
  s_.max_internal_force_N = std::max(s_.max_internal_force_N, internal);
  if (k.t >= t_mid0_ && k.t <= t_mid1_) {
    sum_fl_ += along(k.f_l);
    sum_ff_ += along(k.f_f);
    sum_shift_ += std::abs(along(k.shift));
    ++n_mid_;
  }
  if (internal > cfg_.abort_internal_force || est_err > cfg_.abort_estimation_error || !k.car.allFinite()) {
    abort(k.t, internal > cfg_.abort_internal_force ? "internal force limit" : "estimation error limit");
    return false;
  }
  return true;
}

void SummaryBuilder::abort(double t, const std::string& reason) {
  if (!s_.converged) return;
  s_.converged = false;
  s_.abort_reason = reason;
  s_.abort_time = t;
}

Summary SummaryBuilder::finish(const Vec3& x, long ticks_run) const {
  Summary s = s_;
  const double dt = 1.0 / cfg_.control_rate;
  const long n_ticks = std::lround(cfg_.duration / dt);
  s.final_pose = x;
  s.shortfall_mm = 1000.0 * (cfg_.move.head<2>().norm() - along(x));
  s.final_error_mm = 1000.0 * std::abs(along(cfg_.move - x));
  s.final_estimation_error_mm = 1000.0 * std::abs(along(last_.reference - last_.x_ef));
  s.reference_shift_mm = n_mid_ ? 1000.0 * sum_shift_ / static_cast<double>(n_mid_) : 0.0;
  s.leader_force_N = n_mid_ ? sum_fl_ / static_cast<double>(n_mid_) : 0.0;
  s.follower_force_N = n_mid_ ? sum_ff_ / static_cast<double>(n_mid_) : 0.0;
  s.sim_time_s = static_cast<double>(std::min(ticks_run, n_ticks)) * dt;
  return s;
}

std::string summaryJson(const Summary& s) {
  nlohmann::ordered_json j;
  j["mode"] = s.mode;
  j["final_pose"] = {s.final_pose.x(), s.final_pose.y(), s.final_pose.z()};
  j["shortfall_mm"] = s.shortfall_mm;
  j["final_error_mm"] = s.final_error_mm;
  j["max_estimation_error_mm"] = s.max_estimation_error_mm;
  j["final_estimation_error_mm"] = s.final_estimation_error_mm;
  j["leader_force_N"] = s.leader_force_N;
  j["follower_force_N"] = s.follower_force_N;
  j["max_internal_force_N"] = s.max_internal_force_N;
  j["friction_N"] = s.friction_N;
  j["compliance_shortfall_mm"] = s.compliance_shortfall_mm;
  j["reference_shift_mm"] = s.reference_shift_mm;
  j["converged"] = s.converged;
  if (!s.converged) {
    j["abort_reason"] = s.abort_reason;
    j["abort_time_s"] = s.abort_time;
  }
  j["sim_time_s"] = s.sim_time_s;
  j["wall_time_s"] = s.wall_time_s;
  j["real_time_factor"] = s.real_time_factor;
  return j.dump();
}

}  // namespace icart::experiment
