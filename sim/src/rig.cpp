#include "icart/sim/rig.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace icart::sim {

using control::poseDiff;
using control::rotate;
using control::wrapAngle;

namespace {
double clampAbs(double v, double lim) noexcept { return std::clamp(v, -lim, lim); }
}  // namespace

SimBase::SimBase(const control::CasterGeometry& geometry, const CasterLimits& limits, const Vec3& pose,
                 double initial_steer)
    : kin_(geometry), limits_(limits), pose_(pose) {
  if (!(limits.max_steer_rate > 0.0) || !(limits.max_wheel_accel > 0.0) || !(limits.max_wheel_rate > 0.0))
    throw std::invalid_argument("caster limits must be positive");
  actual_.steer = {initial_steer, initial_steer};
  target_ = actual_;
}

void SimBase::stop() noexcept {
  target_.steer = actual_.steer;
  target_.wheel_rate = {0.0, 0.0};
}

void SimBase::step(double dt) noexcept {
  for (std::size_t i = 0; i < 2; ++i) {
    const double ds = clampAbs(wrapAngle(target_.steer[i] - actual_.steer[i]), limits_.max_steer_rate * dt);
    actual_.steer[i] = wrapAngle(actual_.steer[i] + ds);
    const double goal = clampAbs(target_.wheel_rate[i], limits_.max_wheel_rate);
    actual_.wheel_rate[i] += clampAbs(goal - actual_.wheel_rate[i], limits_.max_wheel_accel * dt);
  }
  body_twist_ = kin_.forward(actual_);
  // Midpoint-heading integration (as control::integrateTwist); the same
  // rotation gives the world twist over the step.
  const double mid = pose_.z() + 0.5 * body_twist_.z() * dt;
  const Vec2 v = rotate(mid, body_twist_.head<2>());
  world_twist_ = {v.x(), v.y(), body_twist_.z()};
  pose_ = {pose_.x() + v.x() * dt, pose_.y() + v.y() * dt, wrapAngle(pose_.z() + body_twist_.z() * dt)};
}

Assembly::Assembly(const AssemblyParams& p, const Vec3& pose) : params_(p), pose_(pose) {
  if (!(p.mass > 0.0) || !(p.inertia > 0.0)) throw std::invalid_argument("assembly: mass and inertia must be positive");
  if (p.friction_force < 0.0 || p.friction_torque < 0.0 || p.static_factor < 1.0)
    throw std::invalid_argument("assembly: friction must be non-negative and static_factor >= 1");
}

void Assembly::step(double dt, const Vec3& applied) noexcept {
  // Translation.
  const Vec2 f_app = applied.head<2>();
  Vec2 v = vel_.head<2>();
  const double speed = v.norm();
  Vec2 f_fr = Vec2::Zero();
  if (speed < params_.stick_speed && f_app.norm() <= params_.static_factor * params_.friction_force) {
    f_fr = -f_app;  // stuck: stiction balances the applied force
    v.setZero();
  } else {
    const Vec2 dir = speed >= params_.stick_speed ? Vec2(v / speed) : Vec2(f_app.normalized());
    f_fr = -params_.friction_force * dir;
    const Vec2 v_new = v + dt * (f_app + f_fr) / params_.mass;
    // Friction stops the body; it never drives it backwards.
    v = (v_new.dot(dir) < 0.0 && (f_app.dot(dir) < params_.friction_force)) ? Vec2(Vec2::Zero()) : v_new;
  }
  // Rotation.
  const double m_app = applied.z();
  double w = vel_.z();
  double m_fr = 0.0;
  if (std::abs(w) < params_.stick_rate && std::abs(m_app) <= params_.static_factor * params_.friction_torque) {
    m_fr = -m_app;
    w = 0.0;
  } else {
    const double dir = std::abs(w) >= params_.stick_rate ? std::copysign(1.0, w) : std::copysign(1.0, m_app);
    m_fr = -params_.friction_torque * dir;
    const double w_new = w + dt * (m_app + m_fr) / params_.inertia;
    w = (w_new * dir < 0.0 && m_app * dir < params_.friction_torque) ? 0.0 : w_new;
  }
  vel_ = {v.x(), v.y(), w};
  friction_ = {f_fr.x(), f_fr.y(), m_fr};
  // Integrate in the world frame (midpoint heading is irrelevant for a
  // world-frame velocity).
  pose_ = {pose_.x() + v.x() * dt, pose_.y() + v.y() * dt, wrapAngle(pose_.z() + w * dt)};
}

CouplingWrench couplingWrench(const CouplingParams& c, const Vec3& anchor, const Vec3& base_pose,
                              const Vec3& base_twist, const Vec3& car_pose, const Vec3& car_twist) noexcept {
  // Rotation of the lifter (anchor) frame, computed once.
  const double th = car_pose.z() + anchor.z();
  const double cc = std::cos(car_pose.z()), sc = std::sin(car_pose.z());
  const bool aligned = anchor.z() == 0.0;  // the usual docking: lifter parallel to the car
  const double ca = aligned ? cc : std::cos(th), sa = aligned ? sc : std::sin(th);
  const Vec2 r(cc * anchor.x() - sc * anchor.y(), sc * anchor.x() + cc * anchor.y());  // centre -> anchor
  const Vec2 p_anchor = car_pose.head<2>() + r;
  const Vec2 v_anchor = control::pointVelocity(car_twist, r);
  auto toAnchor = [&](const Vec2& w) { return Vec2(ca * w.x() + sa * w.y(), -sa * w.x() + ca * w.y()); };
  // Deflection and its rate in the lifter frame.
  const Vec2 d_xy = toAnchor(base_pose.head<2>() - p_anchor);
  const Vec2 dv_xy = toAnchor(base_twist.head<2>() - v_anchor);
  const Vec3 defl(d_xy.x(), d_xy.y(), wrapAngle(base_pose.z() - th));
  const Vec3 rate(dv_xy.x(), dv_xy.y(), base_twist.z() - car_twist.z());
  const Vec3 on_robot_anchor = -(c.stiffness.cwiseProduct(defl) + c.damping.cwiseProduct(rate));
  // On the robot, in its base frame (rotated by the small angular deflection).
  // The angular deflection is tiny; its series is exact to rounding below 1e-2 rad.
  const double dz = defl.z();
  const bool small = std::abs(dz) < 1e-2;
  const double cd = small ? 1.0 - 0.5 * dz * dz : std::cos(dz);
  const double sd = small ? dz - dz * dz * dz / 6.0 : std::sin(dz);
  CouplingWrench out;
  out.on_robot_body = {cd * on_robot_anchor.x() + sd * on_robot_anchor.y(),
                       -sd * on_robot_anchor.x() + cd * on_robot_anchor.y(), on_robot_anchor.z()};
  // Reaction on the assembly at the anchor, moved to the car centre.
  const Vec2 fw(-(ca * on_robot_anchor.x() - sa * on_robot_anchor.y()), -(sa * on_robot_anchor.x() + ca * on_robot_anchor.y()));
  out.on_assembly_world = {fw.x(), fw.y(), -on_robot_anchor.z() + r.x() * fw.y() - r.y() * fw.x()};
  return out;
}

Rig::Rig(const RigParams& p, const Vec3& car_pose)
    : params_(p),
      bases_{SimBase(p.geometry, p.limits, control::compose(car_pose, p.anchors[0]), p.initial_steer),
             SimBase(p.geometry, p.limits, control::compose(car_pose, p.anchors[1]), p.initial_steer)},
      assembly_(p.assembly, car_pose),
      rng_(p.seed) {
  if (p.substeps < 1) throw std::invalid_argument("rig: substeps must be at least 1");
  sample();
}

void Rig::command(int robot, const control::CasterState& target) noexcept { bases_[idx(robot)].command(target); }

void Rig::step(double dt) noexcept {
  // The stiff part (couplings and the assembly) takes `substeps` substeps;
  // the bases are velocity sources whose casters change slowly under their
  // limits, so they take one step per period and are interpolated linearly
  // in between.
  const double h = dt / params_.substeps;
  std::array<Vec3, 2> start{bases_[0].pose(), bases_[1].pose()};
  for (auto& b : bases_) b.step(dt);
  for (int k = 0; k < params_.substeps; ++k) {
    Vec3 on_assembly = Vec3::Zero();
    const double a = static_cast<double>(k) / params_.substeps;
    for (std::size_t i = 0; i < 2; ++i) {
      // The first substep starts from the state sample() just evaluated.
      if (k == 0) {
        on_assembly += couplings_[i].on_assembly_world;
        continue;
      }
      const Vec3 pose = start[i] + a * control::poseDiff(bases_[i].pose(), start[i]);
      on_assembly += couplingWrench(params_.coupling, params_.anchors[i], pose, bases_[i].worldTwist(),
                                    assembly_.pose(), assembly_.twist())
                         .on_assembly_world;
    }
    assembly_.step(h, on_assembly);
  }
  sample();
}

void Rig::sample() noexcept {
  for (std::size_t i = 0; i < 2; ++i) {
    couplings_[i] = couplingWrench(params_.coupling, params_.anchors[i], bases_[i].pose(), bases_[i].worldTwist(),
                                   assembly_.pose(), assembly_.twist());
    true_wrench_[i] = couplings_[i].on_robot_body;
    const SensorNoise& n = params_.noise;
    Vec3 w = true_wrench_[i];
    if (n.force > 0.0) {
      w.x() += n.force * normal_(rng_);
      w.y() += n.force * normal_(rng_);
    }
    if (n.moment > 0.0) w.z() += n.moment * normal_(rng_);
    sensed_[i] = w;
    control::CasterState e = bases_[i].casters();
    const double bias = i == 1 ? n.wheel_bias : 0.0;
    for (std::size_t c = 0; c < 2; ++c) {
      if (n.steer > 0.0) e.steer[c] += n.steer * normal_(rng_);
      double scale = 1.0 + bias;
      if (n.wheel_rate > 0.0) scale += n.wheel_rate * normal_(rng_);
      e.wheel_rate[c] *= scale;
    }
    encoders_[i] = e;
  }
}

}  // namespace icart::sim
