#include "icart/robot_agent/garage.hpp"

#include "icart/layout/car_mass.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace icart::robot_agent {

void TrajectoryReference::at(double t, Vec3& pos, Vec3& vel) const noexcept {
  const auto& v = *traj_;
  if (v.empty()) {
    pos.setZero();
    vel.setZero();
    return;
  }
  const double s = t - t0_;
  if (s <= v.front().t) {
    pos = Vec3(v.front().x, v.front().y, v.front().theta);
    vel.setZero();
    return;
  }
  if (s >= v.back().t) {
    pos = Vec3(v.back().x, v.back().y, v.back().theta);
    vel.setZero();
    return;
  }
  const auto it = std::upper_bound(v.begin(), v.end(), s, [](double a, const TrajPoint& p) { return a < p.t; });
  const TrajPoint& b = *it;
  const TrajPoint& a = *(it - 1);
  const double u = b.t > a.t ? (s - a.t) / (b.t - a.t) : 0.0;
  pos = Vec3(a.x + u * (b.x - a.x), a.y + u * (b.y - a.y), control::wrapAngle(a.theta + u * (b.theta - a.theta)));
  vel = Vec3(a.vx + u * (b.vx - a.vx), a.vy + u * (b.vy - a.vy), a.omega + u * (b.omega - a.omega));
}

GarageExecutor::GarageExecutor(const AgentParams& params, const Vec3& base_pose)
    : params_(params),
      kin_(params.geometry),
      tracker_(params.tracker),
      solo_(kin_, tracker_, Vec3::Zero(), params.coupling_stiffness),
      filter_(params.localisation) {
  solo_.reset(base_pose);
  filter_.reset(0.0, base_pose);
  hold_ = base_pose;
  for (auto& p : pool_) (void)free_.push(&p);
}

StepPlan* GarageExecutor::acquire() noexcept {
  StepPlan* p = nullptr;
  return free_.pop(p) ? p : nullptr;
}

control::Load carried_load(const StepPlan& plan, const AgentParams& params) {
  const double offset = std::hypot(params.base_in_car.x(), params.base_in_car.y());
  return {plan.car_mass_kg + 2.0 * params.lifter_mass_kg,
          layout::carried_yaw_inertia(plan.car_mass_kg, plan.car_length, plan.car_width, params.lifter_mass_kg, offset)};
}

AgentParams transport_params(const StepPlan& plan, const AgentParams& params) {
  AgentParams p = params;
  p.role = plan.role;
  p.stop_along_reference = true;  // a cancel or a lost server slows the car down along its path
  p.stop_jerk_time = GarageExecutor::kStopJerkTime;
  p.partner_wait = GarageExecutor::kPartnerWait;  // the partner's step may reach it later (AgentParams::partner_wait)
  if (params.gains_follow_load && plan.car_mass_kg > 0)
    p.controller = control::scale_for_load(params.controller, params.tuned_load, carried_load(plan, p));
  if (params.impedance_at_anchor) p.controller.anchor = params.base_in_car.head<2>();
  p.controller.count_deflection = params.count_deflection;
  return p;
}

void GarageExecutor::prepare(StepPlan& plan, const AgentParams& params) {
  plan.core.reset();
  plan.ref.reset();
  if (plan.kind != StepKind::kTransport) return;
  plan.ref = std::make_unique<TrajectoryReference>(&plan.traj);
  if (plan.role == Role::kLeader && plan.traj.empty()) throw std::invalid_argument("a leader's transport needs a trajectory");
  plan.core.emplace(transport_params(plan, params), Vec3::Zero(), plan.role == Role::kLeader ? plan.ref.get() : nullptr);
}

void GarageExecutor::submit(StepPlan* plan) noexcept { (void)ready_.push(plan); }

const Vec3& GarageExecutor::odometry() const noexcept {
  if (active_ && active_->core) return active_->core->frontEnd().odometry();
  return solo_.odometry();
}
Vec3 GarageExecutor::pose() const noexcept { return filter_.pending().apply(odometry()); }

void GarageExecutor::localise(const SensorSample& s) noexcept {
  if (!params_.use_pose_fix) return;
  const bool transport = active_ && started_ && active_->kind == StepKind::kTransport;
  const Vec3 odom = odometry();
  filter_.record(s.t, odom);
  if (s.pose_fix) (void)filter_.fuse(s.fix_t, s.fix_pose);
  const bool may_move = !s.lifted || (transport && active_->role == Role::kLeader);
  if (!may_move || filter_.pending().identity()) return;
  const double dt = params_.controller.dt;
  const control::PoseCorrection q = filter_.take(dt / std::max(params_.localisation_blend_s, dt), odom);
  if (transport) {
    active_->core->correctPose(q);
    return;
  }
  solo_.correct(q);
  // A robot holding still stays where it is: its hold pose was taken in the
  // frame the correction moves (a follower's, after a transport it could not
  // correct, is off by the transport's drift). A path is the plan's, in the
  // world: a robot on one goes where the correction says the path is.
  hold_ = q.apply(hold_);
}

AgentState GarageExecutor::state() const noexcept {
  if (active_ && active_->core) return active_->core->state();
  return state_;
}
StopCause GarageExecutor::cause() const noexcept { return cause_; }

void GarageExecutor::progress(double fraction) noexcept {
  StepEvent e;
  e.kind = StepEvent::kProgress;
  e.job_id = active_->job_id;
  e.session = active_->session;
  e.step_id = active_->step_id;
  e.fraction = std::clamp(fraction, 0.0, 1.0);
  e.t = now_;
  (void)events_.push(e);
}

void GarageExecutor::finish(StepEvent::Kind kind, StopCause cause, const char* reason) noexcept {
  StepEvent e;
  e.kind = kind;
  e.job_id = active_->job_id;
  e.session = active_->session;
  e.step_id = active_->step_id;
  e.fraction = 1.0;
  e.t = now_;
  e.cause = cause;
  if (reason) std::strncpy(e.reason.data(), reason, e.reason.size() - 1);
  (void)events_.push(e);
  if (active_->core && started_) {  // back to driving alone, from where the transport left the base
    solo_.reset(active_->core->frontEnd().odometry());
    if (active_->core->state() != AgentState::kRunning) {
      state_ = AgentState::kHolding;
      cause_ = active_->core->cause();
    }
  }
  hold_ = solo_.odometry();
  (void)free_.push(active_);
  active_ = nullptr;
  started_ = false;
  path_stopping_ = false;
}

void GarageExecutor::begin(double t, PartnerLink& link) noexcept {
  StepPlan* p = active_;
  started_ = true;
  start_t_ = t;
  lifted_t_ = -1.0;
  next_progress_ = t + 1.0;
  finishing_ticks_ = -1;
  held_ticks_ = 0;
  path_stopping_ = false;
  end_t_ = p->traj.empty() ? 0.0 : p->traj.back().t;
  if (state_ == AgentState::kIdle || state_ == AgentState::kDone) state_ = AgentState::kRunning;
  if (p->kind == StepKind::kTransport) {
    p->ref->setStart(t);
    p->core->restart(solo_.odometry());
    if (p->partner.valid) link.setPeer(p->partner);
  }
  if (p->kind == StepKind::kLift) lift_ = hw::Lift::kUp;
  if (p->kind == StepKind::kLower) lift_ = hw::Lift::kDown;
}

void GarageExecutor::beginAlign(const control::CasterState& encoders) noexcept {
  aligning_ = false;
  const StepPlan& p = *active_;
  if (p.kind != StepKind::kApproach && p.kind != StepKind::kDock && p.kind != StepKind::kReturn) return;
  // Its first motion: the first sample that moves (a planned wait may come first).
  const TrajPoint* first = nullptr;
  for (const auto& q : p.traj)
    if (std::hypot(q.vx, q.vy) > 1e-3 || std::abs(q.omega) > 1e-3) {
      first = &q;
      break;
    }
  if (!first) return;
  const double th = solo_.odometry().z();
  const double c = std::cos(th), s = std::sin(th);
  const Vec3 body(c * first->vx + s * first->vy, -s * first->vx + c * first->vy, first->omega);
  // Both casters turn to their wheel's direction of travel, or both to the
  // reversed one, whichever needs the smaller turn: never one of each, which
  // would leave them 180 degrees apart for the next step.
  std::array<double, 2> fwd{}, rev{};
  double turn_fwd = 0.0, turn_rev = 0.0;
  for (std::size_t i = 0; i < 2; ++i) {
    const control::Vec2& r = params_.geometry.positions[i];
    fwd[i] = std::atan2(body.y() + body.z() * r.x(), body.x() - body.z() * r.y());
    rev[i] = control::wrapAngle(fwd[i] + 3.14159265358979323846);
    turn_fwd = std::max(turn_fwd, std::abs(control::wrapAngle(fwd[i] - encoders.steer[i])));
    turn_rev = std::max(turn_rev, std::abs(control::wrapAngle(rev[i] - encoders.steer[i])));
  }
  if (std::min(turn_fwd, turn_rev) <= kAlignStart) return;
  align_steer_ = turn_fwd <= turn_rev ? fwd : rev;
  aligning_ = true;
  align_until_ = now_ + kAlignMaxTime;
}

// A path step's stop. The robot keeps to its path; what changes is the pace
// (StopPace, agent.hpp): its speed falls at the stop deceleration, reached
// with a bounded jerk, then the step fails with the cause once it is still.
void GarageExecutor::beginPathStop(StopCause why, double rel, double dt) noexcept {
  path_stopping_ = true;
  stop_why_ = why;
  const TrajectoryReference ref(&active_->traj);
  pace_.begin(ref, std::clamp(rel, 0.0, end_t_), dt, params_.safety.decel, params_.safety.yaw_decel, kStopJerkTime);
}

void GarageExecutor::pathStop(double dt, control::ControlTarget& target) noexcept {
  const TrajectoryReference ref(&active_->traj);
  Vec3 pos, vel;
  pace_.step(ref, dt, pos, vel);
  target.pose = pos;
  target.rate = vel;
  if (pace_.still() || pace_.time() >= end_t_) {
    target.rate.setZero();
    finish(StepEvent::kFailed, stop_why_, to_string(stop_why_).data());
    hold_ = pos;  // hold on the path, where the reference stopped
  }
}

CommandSample GarageExecutor::step(const TickInput& in, PartnerLink& link) noexcept {
  const double dt = params_.controller.dt;
  const double t = in.sensor.t;
  now_ = t;
  CommandSample c;
  c.tick = in.sensor.tick;
  if (!active_) {
    StepPlan* p = nullptr;
    if (ready_.pop(p)) {
      active_ = p;
      started_ = false;
      beginAlign(in.sensor.encoders);  // turns the casters while it waits for its start, too
    }
  }
  // A step with a start instant waits for it. One that arrives a little late
  // runs from that instant all the same (it catches up the few centimetres a
  // path moves from rest in that time), so both robots stay on one time base;
  // one much later starts from now.
  // A step that came in an older server session than the link's is stopped
  // as if the server were lost (the new server knows nothing of it).
  const bool lost =
      in.server_lost || (active_ && static_cast<std::int32_t>(active_->session - in.server_session) < 0);
  if (active_ && !started_ && !(active_->start_s > t) && !lost) {
    const double s0 = active_->start_s;
    begin(s0 >= 0 && t - s0 <= kLateStartCatchUp ? s0 : t, link);
  }
  if (!active_) cancel_ = false;  // a cancel between steps cancels nothing
  else if (in.cancel) cancel_ = true;
  const double rel = t - start_t_;
  const bool in_transport = active_ && started_ && active_->kind == StepKind::kTransport;
  if (in_transport) {
    StepPlan& p = *active_;
    AgentCore& core = *p.core;
    TickInput tin = in;
    tin.cancel = cancel_;
    tin.server_lost = lost;
    const TickOutput out = core.step(tin);
    if (out.send_link) (void)link.send(out.link);
    const double ref_rel = rel - core.referenceWait();  // the leader's reference time
    c = out.command;
    if (t >= next_telemetry_) {
      next_telemetry_ = t + kTelemetryPeriod;
      TelemetryPoint tp;
      tp.job_id = p.job_id;
      tp.session = p.session;
      tp.step_id = p.step_id;
      tp.role = p.role;
      tp.t = t;
      tp.force = out.wrench;
      tp.estimate = out.command.estimate;
      (void)telemetry_.push(tp);
    }
    c.lift = lift_;
    if (core.state() != AgentState::kRunning) {
      if (!core.pacedStop()) {
        // A limit or a lost link: the controller's stop, the target
        // decelerating from its last rate at the stop deceleration; the step
        // is given up once it holds (giving it up at once had the robot hold
        // its pose from one tick to the next: 1.28 m/s^2 on the car when the
        // follower died mid-transport, 0.90 with the deceleration).
        if (core.state() == AgentState::kHolding)
          finish(StepEvent::kFailed, core.cause(), to_string(core.cause()).data());
      } else if (core.state() == AgentState::kHolding) {
        // A paced stop is over (the car still, on its path). The leader goes
        // on for a moment so that the follower hears it holds.
        if (p.role == Role::kFollower || ++held_ticks_ > kHoldFlagTicks)
          finish(StepEvent::kFailed, core.cause(), to_string(core.cause()).data());
      }
    } else if (p.role == Role::kLeader) {
      if (finishing_ticks_ < 0 && ref_rel > end_t_ + 1.0) {
        core.setLinkFlags(kLinkFlagDone);
        finishing_ticks_ = 0;
      }
      if (finishing_ticks_ >= 0 && ++finishing_ticks_ > 200) finish(StepEvent::kCompleted, StopCause::kNone, nullptr);
    } else if (core.peerFlags() & kLinkFlagDone) {
      finish(StepEvent::kCompleted, StopCause::kNone, nullptr);
    }
    if (active_ && t >= next_progress_) {
      next_progress_ += 1.0;
      if (p.role == Role::kLeader && end_t_ > 0) progress(ref_rel / end_t_);
    }
    localise(in.sensor);
    return c;
  }
  // Driving alone (or holding still).
  (void)(first_ ? solo_.measure(in.sensor.wrench) : solo_.update(in.sensor.encoders, in.sensor.wrench, dt));
  first_ = false;
  control::ControlTarget target;
  target.pose = hold_;
  const bool path_step = active_ && (active_->kind == StepKind::kApproach || active_->kind == StepKind::kDock ||
                                     active_->kind == StepKind::kReturn);
  if (active_ && (cancel_ || lost) && !path_stopping_) {
    const StopCause why = cancel_ ? StopCause::kCancel : StopCause::kServerLost;
    if (path_step && started_ && !aligning_ && !active_->traj.empty()) {
      beginPathStop(why, rel, dt);  // slow down along the path, then give the step up
    } else {  // not moving (waiting to start, lifting, lowering): give it up at once
      hold_ = solo_.odometry();
      finish(StepEvent::kFailed, why, to_string(why).data());
    }
  }
  if (active_ && aligning_ && !path_stopping_) {
    // Turning the casters to the path's first motion, wheels still (before
    // its start instant too). A path that started meanwhile catches up as a
    // late one does (kLateStartCatchUp), else it starts that much later.
    bool done = t >= align_until_;
    for (std::size_t i = 0; i < 2; ++i)
      done = done && std::abs(control::wrapAngle(align_steer_[i] - in.sensor.encoders.steer[i])) < kAlignDone;
    aligning_ = !done;
    if (!aligning_ && started_) start_t_ = std::max(start_t_, t - kLateStartCatchUp);
    if (aligning_) {
      c.casters.steer = align_steer_;
      c.casters.wheel_rate = {0.0, 0.0};
      c.lift = lift_;
      c.state = state();
      c.cause = cause_;
      localise(in.sensor);
      return c;
    }
  }
  if (active_ && !started_) {
    // waiting for the start instant: hold still where the last step ended
  } else if (active_ && path_stopping_) {
    pathStop(dt, target);
  } else if (active_) {
    StepPlan& p = *active_;
    switch (p.kind) {
      case StepKind::kApproach:
      case StepKind::kDock:
      case StepKind::kReturn: {
        if (p.traj.empty()) {
          finish(StepEvent::kCompleted, StopCause::kNone, nullptr);
          break;
        }
        TrajectoryReference ref(&p.traj);
        ref.setStart(start_t_);
        ref.at(t, target.pose, target.rate);
        const Vec3 err = control::poseDiff(target.pose, solo_.odometry());
        if (t >= next_progress_) {
          next_progress_ += 1.0;
          progress(end_t_ > 0 ? rel / end_t_ : 1.0);
        }
        // A dock ends only once the robot has settled on its docked pose: the
        // lifter takes the car wherever the robot stands (within the
        // simulator's 5 cm), and a transport from a robot 1.3 cm out of its
        // place (a dock that ended on the old 5 cm test) failed at once.
        const bool dock = p.kind == StepKind::kDock;
        const double tol_xy = dock ? kDockSettle : 0.05, tol_th = dock ? kDockSettleRad : 0.05;
        if (rel >= end_t_ && err.head<2>().norm() < tol_xy && std::abs(err.z()) < tol_th) {
          hold_ = target.pose;
          finish(StepEvent::kCompleted, StopCause::kNone, nullptr);
        } else if (rel > end_t_ + 15.0) {
          hold_ = solo_.odometry();
          finish(StepEvent::kFailed, StopCause::kNone, "did not reach the end of its path");
        }
        break;
      }
      case StepKind::kLift:
        if (in.sensor.lifted) {
          // Give way to the coupling until it is unloaded (kLiftRelaxForce).
          if (lifted_t_ < 0) lifted_t_ = t;
          const Vec3& w = in.sensor.wrench;  // on the robot, its base frame
          if ((w.head<2>().norm() < kLiftRelaxForce && std::abs(w.z()) < kLiftRelaxMoment) ||
              t - lifted_t_ > kLiftRelaxMaxTime) {
            lifted_t_ = -1.0;
            hold_ = solo_.odometry();
            target.pose = hold_;
            finish(StepEvent::kCompleted, StopCause::kNone, nullptr);
            break;
          }
          // The base moves along the force, rotated to the world frame; each
          // axis relaxes with time constant kLiftRelaxTau.
          const control::Vec2 f = control::rotate(solo_.odometry().z(), w.head<2>());
          const Vec3& k = params_.coupling_stiffness;
          target.rate = Vec3(f.x() / k.x() / kLiftRelaxTau, f.y() / k.y() / kLiftRelaxTau, w.z() / k.z() / kLiftRelaxTauYaw);
          hold_ += target.rate * dt;
          target.pose = hold_;
        } else if (rel > 5.0) {
          finish(StepEvent::kFailed, StopCause::kNone, "the lifter did not take hold of the car");
        }
        break;
      case StepKind::kLower:
        if (!in.sensor.lifted) finish(StepEvent::kCompleted, StopCause::kNone, nullptr);
        else if (rel > 5.0) finish(StepEvent::kFailed, StopCause::kNone, "the lifter did not release the car");
        break;
      case StepKind::kTransport:
        break;
    }
  }
  c.casters = solo_.command(target, in.sensor.encoders);
  c.lift = lift_;
  c.state = path_stopping_ ? AgentState::kStopping : state();
  c.cause = path_stopping_ ? stop_why_ : cause_;
  localise(in.sensor);
  return c;
}

}  // namespace icart::robot_agent
