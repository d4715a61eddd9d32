#include "icart/robot_agent/agent.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace icart::robot_agent {

using control::ControlTarget;

void StopPace::begin(const Reference& ref, double s, double dt, double decel, double yaw_decel, double jerk_time) noexcept {
  s_ = s;
  Vec3 p0, v0, p1, v1;
  ref.at(s_, p0, v0);
  ref.at(s_ + dt, p1, v1);
  u0_ = v0.head<2>().norm();
  w0_ = std::abs(v0.z());
  T_ = std::max({u0_ / decel, w0_ / yaw_decel, 1e-9});
  jerk_time_ = jerk_time > 0.0 ? jerk_time : 1e-9;
  e_ = 1.0;
  sigma_ = 1.0;
  still_ = false;
  // The path's own tangential acceleration, as a rate of e (continuity).
  const double acc = u0_ > 1e-9 ? (v1.head<2>().norm() - u0_) / dt / u0_
                                : (w0_ > 1e-9 ? (std::abs(v1.z()) - w0_) / dt / w0_ : 0.0);
  ed_ = std::clamp(acc, -1.0 / T_, 1.0 / T_);
}

void StopPace::step(const Reference& ref, double dt, Vec3& pos, Vec3& vel) noexcept {
  if (!still_) {
    const double rate = 1.0 / T_;
    ed_ = std::max(-rate, ed_ - rate / jerk_time_ * dt);
    e_ = std::max(0.0, e_ + ed_ * dt);
    ref.at(s_, pos, vel);
    const double vs = vel.head<2>().norm(), ws = std::abs(vel.z());
    double sigma = 1.0;  // never faster than planned
    if (vs > 1e-9) sigma = std::min(sigma, e_ * u0_ / vs);
    if (ws > 1e-9) sigma = std::min(sigma, e_ * w0_ / ws);
    if (e_ <= 0.0) sigma = 0.0;
    sigma_ = sigma;
    s_ += sigma * dt;
    still_ = sigma <= 0.0;
  }
  ref.at(s_, pos, vel);
  vel *= still_ ? 0.0 : sigma_;
}

AgentCore::AgentCore(const AgentParams& p, const Vec3& base_pose, const Reference* reference)
    : p_(p),
      leader_(p.controller),
      follower_(p.controller),
      kin_(p.geometry),
      tracker_(p.tracker),
      io_(kin_, tracker_, p.base_in_car, p.coupling_stiffness),
      ref_(reference) {
  if (p.role == Role::kLeader && !reference) throw std::invalid_argument("a leader needs a reference");
  if (!(p.link_rate > 0.0)) throw std::invalid_argument("link rate must be positive");
  if (p.link_latency_ticks < 0) throw std::invalid_argument("link latency must be >= 0 ticks");
  if (!(p.safety.link_timeout > 0.0) || !(p.safety.decel > 0.0) || !(p.safety.yaw_decel > 0.0) ||
      !(p.safety.max_force > 0.0) || !(p.safety.max_tracking_error > 0.0))
    throw std::invalid_argument("safety limits must be positive");
  const double dt = p.controller.dt;
  // Same rounding as the in-process experiment (control_rate / link_rate).
  link_period_ = std::max(1L, std::lround((1.0 / dt) / p.link_rate));
  timeout_ticks_ = std::max(1L, std::lround(p.safety.link_timeout / dt));
  if (!(p.partner_wait >= 0.0)) throw std::invalid_argument("partner wait must be >= 0");
  wait_ticks_ = std::lround(p.partner_wait / dt);
  io_.reset(base_pose);
  const Vec3 x0 = io_.measure(Vec3::Zero()).control_point;
  ls_ = leader_.initial(x0);
  fs_ = follower_.initial(x0);
  last_target_.pose = x0;
}

void AgentCore::restart(const Vec3& base_pose) noexcept {
  io_.reset(base_pose);
  const Vec3 x0 = io_.measure(Vec3::Zero()).control_point;
  ls_ = leader_.initial(x0);
  fs_ = follower_.initial(x0);
  last_target_ = control::ControlTarget{};
  last_target_.pose = x0;
  state_ = AgentState::kRunning;
  cause_ = peer_cause_ = StopCause::kNone;
  paced_ = false;
  first_ = true;
  ref_wait_ = 0.0;
  have_seq_ = false;
  held_.setZero();
  held_rest_ = true;
  pending_n_ = 0;
  link_flags_ = peer_flags_ = 0;
}

namespace {
// Stops that leave the controller in charge (a paced stop): nothing is wrong
// with the pair, it is only told to stop.
bool softCause(StopCause c) noexcept { return c == StopCause::kCancel || c == StopCause::kServerLost; }
}  // namespace

void AgentCore::trigger(StopCause c, std::uint64_t tick, const ControlTarget& from, double t) noexcept {
  if (state_ != AgentState::kRunning) return;
  state_ = AgentState::kStopping;
  cause_ = c;
  stop_tick_ = tick;
  stop_target_ = from;
  paced_ = p_.stop_along_reference &&
           (softCause(c) || (c == StopCause::kPeerStopped && softCause(peer_cause_)));
  if (paced_ && p_.role == Role::kLeader)
    pace_.begin(*ref_, t - ref_wait_, p_.controller.dt, p_.safety.decel, p_.safety.yaw_decel, p_.stop_jerk_time);
}

void AgentCore::harden(StopCause c, std::uint64_t tick) noexcept {
  paced_ = false;
  state_ = AgentState::kStopping;
  cause_ = c;
  stop_tick_ = tick;
  stop_target_ = last_target_;
}

void AgentCore::intake(const TickInput& in, std::uint64_t k) noexcept {
  const bool leader = p_.role == Role::kLeader;
  for (int i = 0; i < in.n_link && i < static_cast<int>(in.link.size()); ++i) {
    const LinkMessage& m = in.link[static_cast<std::size_t>(i)];
    if (m.kind != (leader ? LinkKind::kHeartbeat : LinkKind::kDxFr)) continue;
    if (have_seq_ && static_cast<std::int32_t>(m.seq - last_seq_) <= 0) continue;  // old or repeated
    have_seq_ = true;
    last_seq_ = m.seq;
    last_rx_tick_ = k;
    peer_flags_ = m.flags;
    if (m.cause != StopCause::kNone && peer_cause_ == StopCause::kNone) peer_cause_ = m.cause;
    if (!leader) {
      if (pending_n_ == pending_.size()) {  // full: the oldest is superseded anyway
        pending_head_ = (pending_head_ + 1) % pending_.size();
        --pending_n_;
      }
      pending_[(pending_head_ + pending_n_) % pending_.size()] = m;
      ++pending_n_;
    }
  }
  // The follower holds the newest dx_fr that is due.
  while (pending_n_ > 0 && pending_[pending_head_].tick + static_cast<std::uint64_t>(p_.link_latency_ticks) <= k) {
    held_ = pending_[pending_head_].dx_fr;
    held_rest_ = (pending_[pending_head_].flags & kLinkFlagReferenceAtRest) != 0;
    pending_head_ = (pending_head_ + 1) % pending_.size();
    --pending_n_;
  }
}

TickOutput AgentCore::step(const TickInput& in) noexcept {
  TickOutput out;
  const std::uint64_t k = in.sensor.tick;
  const double dt = p_.controller.dt;
  const auto m = first_ ? io_.measure(in.sensor.wrench) : io_.update(in.sensor.encoders, in.sensor.wrench, dt);
  if (first_) last_rx_tick_ = k;
  first_ = false;
  intake(in, k);
  // Start handshake: until the partner is first heard, the leader's
  // reference waits at its start and only partner_wait ends the wait.
  const bool waiting = wait_ticks_ > 0 && !have_seq_;
  if (waiting && state_ == AgentState::kRunning && p_.role == Role::kLeader) ref_wait_ += dt;
  const bool leader = p_.role == Role::kLeader;
  const bool was_running = state_ == AgentState::kRunning;
  bool hardened = false;

  const double t = in.sensor.t;
  if (state_ == AgentState::kRunning) {
    if (in.cancel) trigger(StopCause::kCancel, k, last_target_, t);
    else if (in.server_lost) trigger(StopCause::kServerLost, k, last_target_, t);
    else if (peer_cause_ != StopCause::kNone) trigger(StopCause::kPeerStopped, k, last_target_, t);
    else if (waiting) {
      if (static_cast<long>(k - last_rx_tick_) > wait_ticks_) trigger(StopCause::kLinkLost, k, last_target_, t);
    } else if (!(link_flags_ & kLinkFlagDone) && k > last_rx_tick_ &&
               static_cast<long>(k - last_rx_tick_) > timeout_ticks_)
      trigger(StopCause::kLinkLost, k, last_target_, t);  // (once the leader has said it is done, the
                                                          // follower completes on that and falls silent)
  } else if (paced_ && k > last_rx_tick_ && static_cast<long>(k - last_rx_tick_) > timeout_ticks_) {
    harden(StopCause::kLinkLost, k);  // the partner went silent during the paced stop
    hardened = true;
  }
  ControlTarget target;
  if (state_ == AgentState::kRunning || paced_) {
    if (leader) {
      Vec3 pos, vel;
      if (paced_) pace_.step(*ref_, dt, pos, vel);
      else ref_->at(t - ref_wait_, pos, vel);
      target = leader_.step(ls_, pos, vel, m.control_point, m.wrench);
    } else {
      target = follower_.step(fs_, held_, m.wrench, held_rest_, m.deflection);
    }
    last_target_ = target;
    const bool over_force = m.wrench.head<2>().norm() > p_.safety.max_force;
    const bool off_track = (target.pose - m.control_point).head<2>().norm() > p_.safety.max_tracking_error;
    if (state_ == AgentState::kRunning) {
      if (over_force) trigger(StopCause::kForceLimit, k, target, t);
      else if (off_track) trigger(StopCause::kTrackingLimit, k, target, t);
    } else if (over_force || off_track) {
      harden(over_force ? StopCause::kForceLimit : StopCause::kTrackingLimit, k);
      hardened = true;
    } else if (state_ == AgentState::kStopping) {
      // The paced stop is over: the leader once its reference is still and
      // at rest, the follower once the leader says it holds.
      if (leader ? (pace_.still() && ls_.reference_at_rest) : (peer_flags_ & kLinkFlagHolding) != 0)
        state_ = AgentState::kHolding;
    }
  }
  if (!paced_ && (state_ == AgentState::kStopping || state_ == AgentState::kHolding)) {
    ControlTarget& s = stop_target_;
    const double v = s.rate.head<2>().norm();
    if (v > 0.0) s.rate.head<2>() *= std::max(0.0, v - p_.safety.decel * dt) / v;
    const double w = std::abs(s.rate.z());
    if (w > 0.0) s.rate.z() = std::copysign(std::max(0.0, w - p_.safety.yaw_decel * dt), s.rate.z());
    s.pose += dt * s.rate;
    s.pose.z() = control::wrapAngle(s.pose.z());
    if (s.rate.isZero(0.0)) state_ = AgentState::kHolding;
    target = s;
  }
  out.stopped_now = (was_running && state_ != AgentState::kRunning) || hardened;
  out.wrench = m.wrench;

  if (static_cast<long>(k % static_cast<std::uint64_t>(link_period_)) == 0) {
    out.send_link = true;
    out.link.kind = leader ? LinkKind::kDxFr : LinkKind::kHeartbeat;
    out.link.seq = ++seq_;
    out.link.tick = k;
    out.link.dx_fr = leader ? ls_.dx_fr : Vec3::Zero();
    out.link.cause = cause_;
    out.link.flags = link_flags_;
    if (leader && ls_.reference_at_rest) out.link.flags |= kLinkFlagReferenceAtRest;
    if (paced_ && state_ == AgentState::kHolding) out.link.flags |= kLinkFlagHolding;
  }

  CommandSample& c = out.command;
  c.tick = k;
  c.casters = io_.command(target, in.sensor.encoders);
  c.lift = hw::Lift::kKeep;
  c.state = state_;
  c.cause = cause_;
  if (leader) {
    c.estimate = ls_.reference;
    c.aux = ls_.shift;
    c.dx_fr = ls_.dx_fr;
  } else {
    c.estimate = fs_.est.x_ef;
    c.aux = held_;
    c.dx_fr = held_;
  }
  return out;
}

}  // namespace icart::robot_agent
