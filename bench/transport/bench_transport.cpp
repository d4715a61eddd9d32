// icart-bench-transport: the transport envelope. Randomised, seeded
// transports run in process through the garage's own code: two
// GarageExecutors (the agent's step executor and the paper's controllers)
// linked over loopback UDP, on a pair of robots of the simulated garage
// (GarageWorld), stepped in lockstep at 1 kHz. Each run lifts a car the
// robots stand docked at (the follower off its docked pose by up to the
// simulator's docking tolerance) and carries it along one move at the demo
// garage's transport limits: straight along or across the robots' long
// axis, an arc down to the tightest radius those limits allow, a turn in
// place or an S-bend. Masses, friction, sensor noise, odometry drift, link
// loss and latency are drawn per run. It prints one JSON object
// (docs/control.md, "The transport envelope").
#include "icart/layout/car_mass.hpp"
#include "icart/layout/layout.hpp"
#include "icart/layout/trajectory.hpp"
#include "icart/robot_agent/garage.hpp"
#include "icart/robot_agent/link.hpp"
#include "icart/sim/garage_world.hpp"
#include "icart/hw/net.hpp"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "icart/robot_agent/config.hpp"

namespace {

using icart::control::Vec3;
using icart::robot_agent::AgentParams;
using icart::robot_agent::GarageExecutor;
using icart::robot_agent::PartnerLink;
using icart::robot_agent::Role;
using icart::robot_agent::StepEvent;
using icart::robot_agent::StepKind;
using icart::robot_agent::StepPlan;
using icart::robot_agent::TickInput;
using icart::robot_agent::TrajPoint;
using nlohmann::json;

constexpr double kDt = 1e-3;
constexpr double kPi = 3.14159265358979323846;
constexpr double kSampleDt = 0.1;  // the planner's sample period

enum class MoveKind { kAlong, kAcross, kArc, kTurnInPlace, kSBend };
const char* name(MoveKind k) {
  switch (k) {
    case MoveKind::kAlong: return "along";
    case MoveKind::kAcross: return "across";
    case MoveKind::kArc: return "arc";
    case MoveKind::kTurnInPlace: return "turn_in_place";
    case MoveKind::kSBend: return "s_bend";
  }
  return "?";
}

using icart::layout::Trapezoid;

/// One move of the car centre: a path in arc length (heading and travel
/// direction) or a turn in place, time-parametrised within the limits.
struct Move {
  MoveKind kind = MoveKind::kAlong;
  double dist = 0;       // [m] (turn in place: [rad], signed)
  double direction = 0;  // travel direction in the car frame [rad]
  double kappa = 0;      // [1/m], left positive; an S-bend reverses it halfway
};

std::vector<TrajPoint> samples(const Move& m, const Vec3& p0, const icart::layout::TransportLimits& lim) {
  std::vector<TrajPoint> out;
  if (m.kind == MoveKind::kTurnInPlace) {
    const Trapezoid pr(std::abs(m.dist), lim.max_yaw_rate, lim.max_yaw_accel);
    const double sg = m.dist < 0 ? -1.0 : 1.0;
    for (double t = 0;; t += kSampleDt) {
      double s, sp;
      pr.at(t, s, sp);
      out.push_back({t, p0.x(), p0.y(), p0.z() + sg * s, 0, 0, sg * sp});
      if (t >= pr.T) break;
    }
    return out;
  }
  // The yaw rate kappa * v stays within the limit.
  const double v = std::min(lim.max_speed, m.kappa != 0 ? lim.max_yaw_rate / std::abs(m.kappa) : lim.max_speed);
  const Trapezoid pr(m.dist, v, lim.max_accel);
  // Integrate the path in arc length (exact enough at 1 mm steps).
  double x = p0.x(), y = p0.y(), th = p0.z(), s_done = 0;
  // An S-bend reverses its curvature about its middle over the length that
  // keeps the yaw acceleration v^2 dkappa/ds within the limit.
  const double w = std::max(1e-3, std::abs(m.kappa) * v * v / lim.max_yaw_accel);
  auto kappa_at = [&](double s) {
    if (m.kind != MoveKind::kSBend) return m.kappa;
    return m.kappa * std::clamp((m.dist / 2 - s) / w, -1.0, 1.0);
  };
  for (double t = 0;; t += kSampleDt) {
    double s, sp;
    pr.at(t, s, sp);
    while (s_done < s) {
      const double ds = std::min(1e-3, s - s_done);
      const double dir = th + m.direction;
      x += ds * std::cos(dir);
      y += ds * std::sin(dir);
      th += kappa_at(s_done) * ds;
      s_done += ds;
    }
    const double dir = th + m.direction;
    out.push_back({t, x, y, th, sp * std::cos(dir), sp * std::sin(dir), kappa_at(s) * sp});
    if (t >= pr.T) break;
  }
  return out;
}

/// What one run draws.
struct RunSpec {
  int index = 0;
  std::uint64_t seed = 1;
  double mass_kg = 1500, length = 4.6, width = 1.85;
  double friction_scale = 1.0;   // of the nominal rolling coefficient
  double force_noise = 0.5;      // [N]
  double odometry_bias = 0.0;    // relative, robot 1 against robot 0
  double link_drop = 0.1;
  int latency_ticks = 1;
  Vec3 dock_error = Vec3::Zero();  // follower, car frame
  std::array<double, 2> steer{0, 0};
  Move move;
};

struct RunResult {
  RunSpec spec;
  bool completed = false, contact = false;
  std::string reason;
  double est_err_max = 0;         // [m]
  std::vector<double> est_errs;   // every 10 ms while the car moves
  double internal_max = 0;        // [N]
  double min_clearance = -1;      // [m]
  double body_rot_max = 0;        // [rad]
  double placement_err = -1;      // [m], after the lower
  double carried_mass = 0;        // [kg] the simulated assembly's
  bool stable() const { return completed && !contact; }
};

/// Everything drawn from the seed: a car of each mass band, one move kind
/// in turn, and the disturbances.
RunSpec draw(int i, std::uint64_t seed, const std::vector<double>& masses, double tol_m, double tol_rad) {
  RunSpec r;
  r.index = i;
  r.seed = seed * 1000003ULL + static_cast<std::uint64_t>(i);
  std::mt19937_64 g(r.seed);
  auto U = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(g); };
  r.mass_kg = masses[static_cast<std::size_t>(i) % masses.size()];
  // Size by class: kei to large SUV, roughly following the mass.
  const double f = std::clamp((r.mass_kg - 800.0) / 1700.0, 0.0, 1.0);
  r.length = 3.4 + f * 1.6;
  r.width = 1.48 + f * 0.47;
  r.friction_scale = U(0.7, 1.3);
  r.force_noise = 0.5;
  r.odometry_bias = U(-0.01, 0.01);
  r.link_drop = 0.1;
  r.latency_ticks = static_cast<int>(std::uniform_int_distribution<int>(1, 3)(g));
  const double e = U(0.0, tol_m), a = U(-kPi, kPi);
  r.dock_error = Vec3(e * std::cos(a), e * std::sin(a), U(-tol_rad, tol_rad));
  r.steer = {U(-kPi, kPi), U(-kPi, kPi)};
  r.move.kind = static_cast<MoveKind>((i / static_cast<int>(masses.size())) % 5);
  const double sign = U(0, 1) < 0.5 ? -1.0 : 1.0;
  switch (r.move.kind) {
    case MoveKind::kAlong: r.move = {MoveKind::kAlong, U(1.0, 6.0), sign > 0 ? 0.0 : kPi, 0.0}; break;
    case MoveKind::kAcross: r.move = {MoveKind::kAcross, U(0.5, 3.0), sign * kPi / 2, 0.0}; break;
    case MoveKind::kArc: r.move = {MoveKind::kArc, U(2.0, 6.0), sign > 0 ? 0.0 : kPi, U(-0.5, 0.5)}; break;
    case MoveKind::kTurnInPlace: r.move = {MoveKind::kTurnInPlace, sign * U(0.3, kPi / 2), 0.0, 0.0}; break;
    case MoveKind::kSBend: r.move = {MoveKind::kSBend, U(3.0, 7.0), sign > 0 ? 0.0 : kPi, U(0.15, 0.5)}; break;
  }
  return r;
}

struct Options {
  std::string garage;
  bool real_carriage = true;
  bool gains_by_mass = true;
  double coupling_scale = 1.0;  // translational stiffness and damping, of the garage robots'
  
  double torsion_scale = 1.0;   // rotational
  icart::control::Compensation mode = icart::control::Compensation::kOn;
  double estimator_a = 0, estimator_b = 0;  // 0: the config's
  bool at_anchor = AgentParams{}.impedance_at_anchor;       // the agent's defaults
  bool count_deflection = AgentParams{}.count_deflection;
  int trace = -1;  // run whose time series goes to stderr
};

/// Two executors docked either side of one car, stepped tick by tick.
class Pair {
 public:
  Pair(const Options& o, const icart::layout::Layout& L, const RunSpec& r) : spec_(r), trace_(o.trace == r.index) {
    const auto cfg = icart::robot_agent::default_agent_config();
    icart::sim::GarageWorldOptions wo;
    wo.layout = L;
    wo.carriage.model = o.real_carriage ? icart::sim::CarriageParams::Model::kCar : icart::sim::CarriageParams::Model::kPaperCart;
    wo.carriage.rolling_coefficient *= r.friction_scale;
    wo.coupling.stiffness = wo.coupling.stiffness.cwiseProduct(Vec3(o.coupling_scale, o.coupling_scale, o.torsion_scale));
    wo.coupling.damping = wo.coupling.damping.cwiseProduct(Vec3(o.coupling_scale, o.coupling_scale, o.torsion_scale));
    wo.force_noise = r.force_noise;
    wo.moment_noise = 0.2;
    wo.odometry = {icart::sim::OdometryNoise{0.0, 0.0, 0.0}, icart::sim::OdometryNoise{0.0, r.odometry_bias, 0.0}};
    wo.seed = r.seed;
    car_ = Vec3(20.0, 8.9, kPi / 2);
    wo.cars.push_back({"C1", car_, r.length, r.width, r.mass_kg});
    world_ = std::make_unique<icart::sim::GarageWorld>(wo);
    icart::layout::CarSpec spec = L.max_car;
    spec.length = r.length;
    spec.width = r.width;
    const double off = icart::layout::dock_offset(L.robot, spec);
    params_ = icart::robot_agent::agent_params(cfg);
    params_.controller.dt = kDt;
    params_.controller.mode = o.mode;
    if (o.estimator_a > 0) params_.controller.estimator.a = o.estimator_a;
    if (o.estimator_b > 0) params_.controller.estimator.b = o.estimator_b;
    params_.coupling_stiffness = wo.coupling.stiffness;
    params_.gains_follow_load = o.gains_by_mass;
    params_.impedance_at_anchor = o.at_anchor;
    params_.count_deflection = o.count_deflection;
    params_.link_latency_ticks = r.latency_ticks;
    link_[0] = std::make_unique<PartnerLink>("127.0.0.1", 0, r.link_drop, r.seed ^ 0x5a5aULL);
    link_[1] = std::make_unique<PartnerLink>("127.0.0.1", 0, r.link_drop, r.seed ^ 0xa5a5ULL);
    for (int i = 0; i < 2; ++i) {
      dock_[static_cast<std::size_t>(i)] = Vec3(0, i == 0 ? off : -off, 0);
      const Vec3 stand = dock_[static_cast<std::size_t>(i)] + (i == 1 ? r.dock_error : Vec3::Zero());
      world_->setRobotPose(i, icart::control::compose(car_, stand));
    }
    turn_casters(r.steer);
    for (std::size_t i = 0; i < 2; ++i) exec_[i] = std::make_unique<GarageExecutor>(params_, world_->basePose(static_cast<int>(i)));
  }

  RunResult run(const icart::layout::TransportLimits& lim) {
    RunResult res;
    res.spec = spec_;
    res.carried_mass = world_->carAssembly(0).mass;
    submit(0, StepKind::kLift, {}, -1);
    submit(1, StepKind::kLift, {}, -1);
    if (!run_until_both_end(t() + 5.0) || !both_completed()) return fail(res, "lift: " + reason());
    const double start = t() + 0.5;
    const auto traj = samples(spec_.move, car_, lim);
    submit(0, StepKind::kTransport, traj, start);
    submit(1, StepKind::kTransport, {}, start);
    end_ = {};
    int k = 0;
    while (t() < start + traj.back().t + 30.0 && !(end_[0] && end_[1])) {
      step();
      if (++k % 10 == 0) measure(res, t() >= start && t() <= start + traj.back().t + 1.0);
      if (trace_ && k % 100 == 0) print_trace(t() - start);
    }
    res.completed = both_completed();
    res.reason = res.completed ? "" : reason();
    if (res.completed) {  // set the car down: where it rests is the placement
      submit(0, StepKind::kLower, {}, -1);
      submit(1, StepKind::kLower, {}, -1);
      res.completed = run_until_both_end(t() + 5.0) && both_completed();
      if (!res.completed) res.reason = "lower: " + reason();
    }
    res.contact = !world_->contacts().empty();
    if (!world_->contacts().empty()) res.reason += " contact " + world_->contacts().front().a + " / " + world_->contacts().front().b;
    res.min_clearance = world_->minCarriedClearance().m;
    if (res.completed) {
      const Vec3 c = world_->carPose(0);
      const TrajPoint& e = traj.back();
      res.placement_err = std::hypot(c.x() - e.x, c.y() - e.y);
    }
    return res;
  }

 private:
  static RunResult fail(RunResult r, std::string why) {
    r.reason = std::move(why);
    return r;
  }
  double t() const { return static_cast<double>(tick_) * kDt; }
  void turn_casters(const std::array<double, 2>& steer) {
    icart::control::CasterState c;
    c.steer = steer;
    for (int k = 0; k < 1500; ++k) {
      for (int i = 0; i < 2; ++i) world_->command(i, c, icart::hw::Lift::kKeep);
      world_->step(kDt);
    }
    tick_ += 1500;
  }
  void submit(int i, StepKind kind, std::vector<TrajPoint> traj, double start_s) {
    GarageExecutor& e = *exec_[static_cast<std::size_t>(i)];
    StepPlan* p = e.acquire();
    p->job_id = 1;
    p->step_id = {};
    std::snprintf(p->step_id.data(), p->step_id.size(), "1:%d", static_cast<int>(kind));
    p->kind = kind;
    p->role = i == 0 ? Role::kLeader : Role::kFollower;
    p->traj = std::move(traj);
    p->start_s = start_s;
    p->car_length = spec_.length;
    p->car_width = spec_.width;
    p->car_mass_kg = spec_.mass_kg;
    p->partner = icart::hw::net::make_peer("127.0.0.1", link_[static_cast<std::size_t>(1 - i)]->port());
    AgentParams ap = e.params();
    ap.base_in_car = dock_[static_cast<std::size_t>(i)];
    e.prepare(*p, ap);
    e.submit(p);
    end_ = {};
  }
  void step() {
    for (std::size_t i = 0; i < 2; ++i) {
      const int r = static_cast<int>(i);
      TickInput in;
      in.sensor.tick = tick_;
      in.sensor.t = t();
      in.sensor.encoders = world_->encoders(r);
      in.sensor.wrench = world_->sensorWrench(r);
      in.sensor.lifted = world_->lifted(r);
      while (in.n_link < static_cast<int>(in.link.size()) && link_[i]->receive(in.link[static_cast<std::size_t>(in.n_link)]))
        ++in.n_link;
      cmd_[i] = exec_[i]->step(in, *link_[i]);
      StepEvent e;
      while (exec_[i]->popEvent(e))
        if (e.kind != StepEvent::kProgress) end_[i] = e;
    }
    for (int i = 0; i < 2; ++i) world_->command(i, cmd_[static_cast<std::size_t>(i)].casters, cmd_[static_cast<std::size_t>(i)].lift);
    world_->step(kDt);
    ++tick_;
  }
  bool run_until_both_end(double limit) {
    while (t() < limit && !(end_[0] && end_[1])) step();
    return end_[0] && end_[1];
  }
  bool both_completed() const {
    return end_[0] && end_[1] && end_[0]->kind == StepEvent::kCompleted && end_[1]->kind == StepEvent::kCompleted;
  }
  std::string reason() const {
    for (const auto& e : end_)
      if (e && e->kind == StepEvent::kFailed) return e->reason.data();
    return end_[0] && end_[1] ? "" : "timed out";
  }
  /// World-frame translational force on robot i.
  Eigen::Vector2d world_force(int i) const {
    const Vec3& w = world_->sensorWrench(i);
    const double th = world_->basePose(i).z();
    return {std::cos(th) * w.x() - std::sin(th) * w.y(), std::sin(th) * w.x() + std::cos(th) * w.y()};
  }
  /// One line of the time series: the car, each body against the car, the
  /// world-frame forces, the leader's reference and the follower's estimate.
  void print_trace(double t_rel) const {
    const Vec3 c = world_->carPose(0);
    std::fprintf(stderr, "t %6.2f car %8.4f %8.4f %7.4f", t_rel, c.x(), c.y(), c.z());
    for (int i = 0; i < 2; ++i) {
      const Vec3 b = icart::control::compose(icart::control::inverse(c), world_->basePose(i));
      const Eigen::Vector2d f = world_force(i);
      std::fprintf(stderr, " | b%d %7.4f %7.4f %7.4f f %7.0f %7.0f m %6.0f est %8.4f %8.4f %7.4f st %d", i, b.x(), b.y(), b.z(),
                   f.x(), f.y(), world_->sensorWrench(i).z(), cmd_[static_cast<std::size_t>(i)].estimate.x(),
                   cmd_[static_cast<std::size_t>(i)].estimate.y(), cmd_[static_cast<std::size_t>(i)].estimate.z(),
                   static_cast<int>(cmd_[static_cast<std::size_t>(i)].state));
    }
    std::fprintf(stderr, "\n");
  }
  void measure(RunResult& res, bool moving) {
    const Vec3 c = world_->carPose(0);
    for (int i = 0; i < 2; ++i)
      res.body_rot_max = std::max(res.body_rot_max, std::abs(std::remainder(world_->basePose(i).z() - c.z(), 2 * kPi)));
    // Internal force: what the two robots push against each other, half
    // their forces' difference (each should carry half the load).
    res.internal_max = std::max(res.internal_max, 0.5 * (world_force(0) - world_force(1)).norm());
    if (moving && cmd_[0].state == icart::robot_agent::AgentState::kRunning) {
      // The leader reports its reference r, the follower its estimate x_ef.
      const double e = std::hypot(cmd_[0].estimate.x() - cmd_[1].estimate.x(), cmd_[0].estimate.y() - cmd_[1].estimate.y());
      res.est_errs.push_back(e);
      res.est_err_max = std::max(res.est_err_max, e);
    }
  }

  RunSpec spec_;
  Vec3 car_;
  std::unique_ptr<icart::sim::GarageWorld> world_;
  AgentParams params_;
  std::array<std::unique_ptr<GarageExecutor>, 2> exec_;
  std::array<std::unique_ptr<PartnerLink>, 2> link_;
  std::array<Vec3, 2> dock_{};
  std::array<icart::robot_agent::CommandSample, 2> cmd_{};
  std::array<std::optional<StepEvent>, 2> end_;
  std::uint64_t tick_ = 0;
  bool trace_ = false;
};

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto k = static_cast<std::size_t>(std::ceil(p * static_cast<double>(v.size()))) - 1;
  return v[std::min(k, v.size() - 1)];
}

json summary(const std::vector<RunResult>& rs) {
  std::vector<double> est, placement;
  double est_max = 0, f_max = 0, ratio_max = 0, rot_max = 0, clear_min = 1e9;
  int stable = 0;
  for (const auto& r : rs) {
    stable += r.stable() ? 1 : 0;
    est.insert(est.end(), r.est_errs.begin(), r.est_errs.end());
    est_max = std::max(est_max, r.est_err_max);
    f_max = std::max(f_max, r.internal_max);
    ratio_max = std::max(ratio_max, r.internal_max / (r.carried_mass * icart::sim::kGravity));
    rot_max = std::max(rot_max, r.body_rot_max);
    if (r.min_clearance >= 0) clear_min = std::min(clear_min, r.min_clearance);
    if (r.placement_err >= 0) placement.push_back(r.placement_err);
  }
  const double n = static_cast<double>(rs.size());
  return json{{"runs", rs.size()},
              {"stable_fraction", n > 0 ? stable / n : 0.0},
              {"estimation_error_p99_mm", 1000 * percentile(est, 0.99)},
              {"estimation_error_max_mm", 1000 * est_max},
              {"max_internal_force_N", f_max},
              {"max_internal_force_ratio", ratio_max},
              {"min_carried_clearance_m", clear_min < 1e9 ? clear_min : -1.0},
              {"max_body_rotation_deg", rot_max * 180 / kPi},
              {"placement_error_p99_mm", 1000 * percentile(placement, 0.99)}};
}

double load1() {
  std::ifstream f("/proc/loadavg");
  double l = 0;
  f >> l;
  return l;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"The transport envelope: randomised, seeded transports through the agent's executor and controllers "
               "on a simulated pair, in process."};
  Options o;
  int runs = 500;
  std::uint64_t seed = 1;
  std::vector<double> masses{800, 1200, 1500, 1900, 2300, 2500};
  bool as_json = false, verbose = false;
  std::string source = ".", carriage = "car", gains = "by-mass", mode = "on";
  app.add_option("--runs", runs, "Transports to run")->check(CLI::PositiveNumber);
  app.add_option("--seed", seed, "Seed of every draw");
  app.add_option("--masses", masses, "Car masses [kg], one band each, taken in turn")->check(CLI::Range(500.0, 3000.0));
  app.add_option("--garage", o.garage, "Garage file for the robot, car and transport limits (default: garages/demo.json)");
  app.add_option("--source", source, "Repository root (for the default garage)");
  app.add_option("--carriage", carriage, "car (each car's own mass and friction) or cart (the paper's 146 kg rig)")
      ->check(CLI::IsMember({"car", "cart"}));
  app.add_option("--gains", gains, "by-mass (scaled to each car) or tuned")->check(CLI::IsMember({"by-mass", "tuned"}));
  app.add_option("--compensation", mode, "on or improved")->check(CLI::IsMember({"on", "improved"}));
  app.add_option("--coupling-scale", o.coupling_scale, "Coupling stiffness and damping (x, y) of the garage robots', times this")
      ->check(CLI::PositiveNumber);
  app.add_option("--torsion-scale", o.torsion_scale, "Coupling torsion stiffness and damping of the garage robots', times this")
      ->check(CLI::PositiveNumber);
  app.add_option("--estimator-a", o.estimator_a, "The follower's estimator gain a (default: the config's)");
  app.add_option("--estimator-b", o.estimator_b, "The follower's estimator gain b (default: the config's)");
  std::string at = o.at_anchor ? "anchor" : "centre";
  app.add_option("--impedance-at", at, "centre (the paper's) or anchor (diagonal at each robot's lifter)")
      ->check(CLI::IsMember({"centre", "anchor"}));
  app.add_flag("--count-deflection,!--no-count-deflection", o.count_deflection,
               "The follower counts its coupling's deflection in its motion error (default: as the agent)");
  app.add_option("--trace", o.trace, "Print this run's time series (every 0.1 s) on stderr");
  app.add_flag("--json", as_json, "Print one JSON object");
  app.add_flag("--verbose", verbose, "One line per run on stderr");
  CLI11_PARSE(app, argc, argv);
  o.real_carriage = carriage == "car";
  o.at_anchor = at == "anchor";
  o.gains_by_mass = gains == "by-mass";
  o.mode = mode == "improved" ? icart::control::Compensation::kImproved : icart::control::Compensation::kOn;
  try {
    const auto L = icart::layout::load_layout(o.garage.empty() ? source + "/garages/demo.json" : o.garage);
    const icart::sim::GarageWorldOptions defaults;
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<RunResult> all;
    std::map<double, std::vector<RunResult>> by_mass;
    std::map<std::string, std::vector<RunResult>> by_move;
    for (int i = 0; i < runs; ++i) {
      const RunSpec r = draw(i, seed, masses, defaults.dock_tolerance_m, defaults.dock_tolerance_rad);
      Pair pair(o, L, r);
      RunResult res = pair.run(L.transport);
      if (verbose)
        std::fprintf(stderr, "run %3d %6.0f kg %-13s %s est %.0f mm rot %.2f deg clear %.3f m place %.1f mm %s\n", i, r.mass_kg,
                     name(r.move.kind), res.stable() ? "ok  " : "FAIL", 1000 * res.est_err_max, res.body_rot_max * 180 / kPi,
                     res.min_clearance, 1000 * res.placement_err, res.reason.c_str());
      by_mass[r.mass_kg].push_back(res);
      by_move[name(r.move.kind)].push_back(res);
      all.push_back(std::move(res));
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    json out = summary(all);
    json bm = json::object();
    for (const auto& [m, rs] : by_mass) bm[std::to_string(static_cast<int>(m))] = summary(rs);
    json bk = json::object();
    for (const auto& [k, rs] : by_move) bk[k] = summary(rs);
    out["by_mass"] = bm;
    out["by_move"] = bk;
    out["config"] = {{"seed", seed}, {"carriage", carriage}, {"gains", gains}, {"compensation", mode},
                     {"estimator_a", o.estimator_a}, {"estimator_b", o.estimator_b}, {"impedance_at", at}, {"count_deflection", o.count_deflection},
                     {"coupling_scale", o.coupling_scale}, {"torsion_scale", o.torsion_scale}};
    out["wall_s"] = wall;
    out["load1"] = load1();
    if (as_json) {
      std::cout << out.dump() << "\n";
    } else {
      std::cout << out.dump(2) << "\n";
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "icart-bench-transport: " << e.what() << "\n";
    return 2;
  }
}
