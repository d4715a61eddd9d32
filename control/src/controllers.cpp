#include "icart/control/controllers.hpp"

#include <stdexcept>

namespace icart::control {

namespace {
/// The wrench at the car centre moved to the anchor r (world frame, from
/// the centre): the same force; the moment less the force's lever.
Vec3 to_anchor(const Vec3& f, const Vec2& r) noexcept {
  return {f.x(), f.y(), f.z() - (r.x() * f.y() - r.y() * f.x())};
}
/// A displacement (or rate) of the anchor r moved to the car centre: the
/// same rotation; the translation less the rotation's lever phi x r.
Vec3 to_centre(const Vec3& d, const Vec2& r) noexcept { return {d.x() + d.z() * r.y(), d.y() - d.z() * r.x(), d.z()}; }
/// The model's displacement and rate at the car centre, for an anchor at r
/// from it (world frame).
void model_at_centre(const ImpedanceModel::State& m, const Vec2& r, Vec3& dx, Vec3& dv) noexcept {
  dx = to_centre(m.dx, r);
  dv = to_centre(m.dv, r);
}
}  // namespace

LeaderController::LeaderController(const ControllerParams& p)
    : params_(p), imp_(p.impedance, p.dt), href_(p.estimator, p.dt) {
  if (!(p.improved_tau > 0.0)) throw std::invalid_argument("leader: improved_tau must be positive");
}

LeaderController::State LeaderController::initial(const Vec3& x0) const noexcept {
  State s;
  s.href = ReferenceModel::initial(x0);
  s.reference = x0;
  s.still_time = params_.rest_settle_time;  // at rest until the reference moves
  return s;
}

ControlTarget LeaderController::step(State& s, const Vec3& x_d, const Vec3& xd_rate, const Vec3& x,
                                     const Vec3& f) const noexcept {
  const bool improved = params_.mode == Compensation::kImproved;
  Vec3 r = x_d;
  Vec3 r_rate = xd_rate;
  Vec3 shift_rate = Vec3::Zero();
  if (improved) {
    r = poseDiff(x_d, s.shift);
    r.z() = wrapAngle(r.z());
  }
  s.reference = r;
  s.still_time = xd_rate.norm() > 1e-9 ? 0.0 : s.still_time + params_.dt;
  s.reference_at_rest = s.still_time >= params_.rest_settle_time;
  s.dx_fr = ReferenceModel::frictionDisplacement(s.href, x, r);
  href_.step(s.href, r);
  if (improved) {
    // Moving: follow each robot's friction compliance. Stopping or still:
    // release it, so the pair does not pre-load a car stiction now holds.
    const bool moving = xd_rate.head<2>().norm() > params_.improved_min_speed;
    const Vec3 goal = moving ? Vec3(0.5 * s.dx_fr) : Vec3(Vec3::Zero());
    shift_rate = (goal - s.shift) / params_.improved_tau;
    s.shift += params_.dt * shift_rate;
    r_rate -= shift_rate;
  }
  const Vec2 anchor_w = rotate(x.z(), params_.anchor);
  imp_.step(s.imp, deadband(to_anchor(f, anchor_w), params_.force_deadband));
  Vec3 dx, dv;
  model_at_centre(s.imp, anchor_w, dx, dv);
  ControlTarget out;
  out.pose = r + dx;
  out.pose.z() = wrapAngle(out.pose.z());
  out.rate = r_rate + dv;
  return out;
}

FollowerController::FollowerController(const ControllerParams& p)
    : params_(p), imp_(p.impedance, p.dt), est_(p.estimator, p.dt) {}

FollowerController::State FollowerController::initial(const Vec3& x0) const noexcept {
  State s;
  s.est.x_ef = x0;
  return s;
}

ControlTarget FollowerController::step(State& s, const Vec3& dx_fr, const Vec3& f, bool reference_at_rest,
                                       const Vec3& deflection) const noexcept {
  const Vec2 anchor_w = rotate(s.est.x_ef.z(), params_.anchor);
  imp_.step(s.imp, deadband(to_anchor(f, anchor_w), params_.force_deadband));
  Vec3 dx, dv;
  model_at_centre(s.imp, anchor_w, dx, dv);
  s.u = trajectoryError(params_.mode, params_.count_deflection ? Vec3(dx + deflection) : dx, dx_fr);
  Vec3 est_rate = Vec3::Zero();
  if (reference_at_rest) {
    s.est.w.setZero();  // the reference's rate is zero: so is the estimate's
    if (params_.mode == Compensation::kImproved) {
      // Unload: the estimate moves onto the follower's own motion error.
      est_rate = dx / params_.rest_unload_tau;
      s.est.x_ef += params_.dt * est_rate;
    }
  } else {
    est_rate = est_.rate(s.est, s.u);
    est_.step(s.est, s.u);
  }
  ControlTarget out;
  out.pose = s.est.x_ef + dx;
  out.pose.z() = wrapAngle(out.pose.z());
  out.rate = est_rate + dv;
  return out;
}

BaseTracker::BaseTracker(const BaseTrackerParams& p) : params_(p) {
  if (!(p.kp.minCoeff() >= 0.0)) throw std::invalid_argument("base tracker: kp must be non-negative");
  if (!(p.max_speed > 0.0) || !(p.max_yaw_rate > 0.0))
    throw std::invalid_argument("base tracker: max_speed and max_yaw_rate must be positive");
}

Vec3 BaseTracker::bodyTwist(const ControlTarget& target, const Vec3& base_in_car, const Vec3& base_pose) const noexcept {
  const Vec3 base_target = compose(target.pose, base_in_car);
  const Vec2 r = base_target.head<2>() - target.pose.head<2>();
  const Vec2 v_ff = pointVelocity(target.rate, r);
  const Vec3 err = poseDiff(base_target, base_pose);
  Vec2 v = v_ff + params_.kp.head<2>().cwiseProduct(err.head<2>());
  double w = target.rate.z() + params_.kp.z() * err.z();
  const double speed = v.norm();
  if (speed > params_.max_speed) v *= params_.max_speed / speed;
  if (w > params_.max_yaw_rate) w = params_.max_yaw_rate;
  if (w < -params_.max_yaw_rate) w = -params_.max_yaw_rate;
  const Vec2 vb = rotate(-base_pose.z(), v);
  return {vb.x(), vb.y(), w};
}

}  // namespace icart::control
