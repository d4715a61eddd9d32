// The one adapter from the server's JobPlanner port to icart::planner.
// Keeps the planner's state in step with the garage: the reservation table
// of dispatched jobs, and the cars standing in slots.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>

#include "icart/planner/planner.hpp"
#include "icart/server/server.hpp"

namespace icart::server {
namespace {
namespace rp = api::robot;

std::vector<rp::Sample> samples(const layout::Trajectory& t, std::size_t from = 0,
                                std::size_t to = static_cast<std::size_t>(-1)) {
  std::vector<rp::Sample> out;
  to = std::min(to, t.samples.size());
  for (std::size_t i = from; i < to; ++i) {
    const auto& s = t.samples[i];
    out.push_back(rp::Sample{s.t, s.x, s.y, s.theta, s.vx, s.vy, s.omega});
  }
  return out;
}

std::string seconds(double s) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", s);
  return b;
}

std::string describe(const planner::JobPlan& jp) {
  return std::string(planner::to_string(jp.status)) +
         (jp.failed_part != planner::Part::None ? std::string(" in ") + planner::to_string(jp.failed_part)
                                                : std::string()) +
         (jp.failed_robot.empty() ? "" : " (" + jp.failed_robot + ")") +
         (jp.message.empty() ? "" : ": " + jp.message);
}

PlanOutput::Status map_status(planner::Status s) {
  switch (s) {
    case planner::Status::Found: return PlanOutput::Status::ok;
    case planner::Status::NoPath: return PlanOutput::Status::no_path;
    case planner::Status::Timeout: return PlanOutput::Status::timeout;
    case planner::Status::InvalidStart:
    case planner::Status::InvalidGoal: return PlanOutput::Status::invalid_input;
  }
  return PlanOutput::Status::invalid_input;
}

planner::PlannerOptions planner_options(const PlannerAdapterOptions& o) {
  planner::PlannerOptions po;
  po.bays_for_cars = o.bays_for_cars;
  po.lift_s = o.lift_s;
  po.lower_s = o.lower_s;
  return po;
}

class PlannerAdapter final : public JobPlanner {
 public:
  PlannerAdapter(const layout::Layout& l, const PlannerAdapterOptions& o)
      : layout_(l), planner_(l, planner_options(o)) {}

  PlanOutput plan(const PlanInput& in) override {
    planner::JobRequest rq;
    rq.job_id = std::to_string(in.job_id);
    rq.kind = in.kind == api::JobKind::park ? planner::JobKind::Park : planner::JobKind::Retrieve;
    rq.slot_id = in.slot_id;
    rq.bay_id = in.bay_id;
    rq.car = car_spec(in.car);
    rq.car_pose = to_layout(in.car_pickup);  // a retrieve's: where its park measured it
    rq.robots[0] = planner::RobotStart{in.leader_id, to_layout(in.leader_start), to_layout(in.leader_home)};
    rq.robots[1] = planner::RobotStart{in.follower_id, to_layout(in.follower_start), to_layout(in.follower_home)};
    rq.start_time = in.start_time_s;
    for (const auto& p : in.standing_robots) rq.standing_robots.push_back(to_layout(p));
    for (const auto& c : in.extra_cars) rq.extra_cars.push_back(planner::CarObstacle{car_spec(c.car), to_layout(c.pose)});
    rq.deadline = std::chrono::steady_clock::now() +
                  std::chrono::microseconds(static_cast<std::int64_t>(in.time_limit_s * 1e6));

    const std::size_t own_extra = rq.extra_cars.size();
    for (const auto& c : in.waiting_cars) rq.extra_cars.push_back(planner::CarObstacle{car_spec(c.car), to_layout(c.pose)});

    PlanOutput out;
    // The planner tries both side assignments and both orders of the pair
    // itself; its answer does not depend on which robot is listed first.
    const planner::JobPlan jp = planner_.plan_job(rq, table_);
    if (!jp.found()) {
      out.status = map_status(jp.status);
      out.reason = describe(jp);
      // The planner's statuses do not say whether other jobs are what is in
      // the way (a reserved motion or place, a car waiting for its pair): ask
      // it again without them. A plan then means waiting may clear the way.
      if (!table_.entries().empty() || !in.waiting_cars.empty()) {
        planner::JobRequest alone = rq;
        alone.extra_cars.resize(own_extra);
        alone.deadline = std::chrono::steady_clock::now() +
                         std::chrono::microseconds(static_cast<std::int64_t>(in.time_limit_s * 1e6));
        const planner::ReservationTable none(table_.check_dt(), table_.margin());
        if (planner_.plan_job(alone, none).found()) {
          out.status = PlanOutput::Status::blocked;
          out.reason = "the way is taken by other jobs: " + out.reason;
        }
      }
      return out;
    }
    if (auto c = table_.commit(jp.reservations)) {  // found against these very reservations: not expected
      out.status = PlanOutput::Status::blocked;
      out.reason = "plan conflicts with job " + c->job_id + " (" + c->label + ")";
      return out;
    }
    planned_[rq.job_id] = jp.reservations;
    const double ins = layout_.robot.insertion;
    for (const auto& rpn : jp.robots) {
      const bool lead = rpn.robot_id == in.leader_id;
      const std::size_t k = planner::dock_start_index(rpn.approach, ins);
      auto& approach = lead ? out.leader_approach : out.follower_approach;
      auto& dock = lead ? out.leader_dock : out.follower_dock;
      approach = samples(rpn.approach, 0, k + 1);
      dock = samples(rpn.approach, k);
      (lead ? out.leader_return : out.follower_return) = samples(rpn.ret);
      (lead ? out.leader_dock_offset : out.follower_dock_offset) =
          api::Pose2{rpn.dock_offset.x, rpn.dock_offset.y, rpn.dock_offset.theta};
    }
    out.transport = samples(jp.transport);
    out.status = PlanOutput::Status::ok;
    return out;
  }

  void release(std::int64_t job_id) override {
    table_.release(std::to_string(job_id));
    planned_.erase(std::to_string(job_id));
  }

  // The job runs delay_s behind its plan from from_s on. Its reservations as
  // planned are moved: one standing still at from_s (its motion over) holds
  // its last pose longer; one moving at from_s keeps only its rest, held at
  // its pose at from_s until then; the later ones move later as a whole,
  // hold_from kept, so the robots (and the car) are held where they stand
  // until they move; those over before from_s stay. The smallest delay >=
  // delay_s (in steps of the planner's wait step) that is clear of every
  // other job's reservations is committed in their place; if there is none
  // within kMaxExtraWait, the answer is blocked, with the first conflict.
  Retimed retime(std::int64_t job_id, double from_s, double delay_s) override {
    const std::string id = std::to_string(job_id);
    const auto it = planned_.find(id);
    if (it == planned_.end() || !std::isfinite(delay_s) || delay_s < 0) return {};
    const auto& base = it->second;
    const double step = planner_.options().wait_step;
    // Now, on the plan clock: the step cannot start before from_s + delay_s.
    // What the re-timed reservations cover before it is history: checked, a
    // conflict there (the robots' standing, extended, against a motion of
    // another job that has passed by meanwhile) held a step "whatever the
    // delay" until that job ended (54 s in a 3-pair run).
    const double now_s = from_s + delay_s;
    // A motion under way at from_s (the approach, whose last part is the
    // dock) keeps only what is left of it: from its pose at from_s, where the
    // robot stands until it goes on d later. Moving it whole would put the
    // part it has driven already back into the garage d later, across other
    // jobs' later motions (the 3-pair run held a dock 900 s for a conflict of
    // its own past approach).
    auto moved_by = [&](double d) {
      std::vector<planner::Reservation> moved = base;
      for (auto& r : moved) {
        auto& smp = r.trajectory.samples;
        if (!smp.empty() && smp.front().t < from_s - 1e-9 && smp.back().t > from_s + 1e-9) {
          std::size_t k = 0;
          while (k + 1 < smp.size() && smp[k + 1].t <= from_s + 1e-9) ++k;
          smp.erase(smp.begin(), smp.begin() + static_cast<std::ptrdiff_t>(k));
          r.hold_from = std::max(r.hold_from, from_s);
        }
        if (r.trajectory.end_time() > from_s + 1e-9) {
          // One standing at its first pose at from_s keeps its hold_from (it
          // stands there until it moves); one that begins later (a return
          // from the slot the transport has not reached yet) begins d later.
          if (r.hold_from > from_s + 1e-9) r.hold_from += d;
          r.trajectory = layout::shifted(r.trajectory, d);
          r.hold_from = std::min(r.hold_from, r.trajectory.start_time());
          if (std::isfinite(r.hold_until)) r.hold_until += d;
        } else if (std::isfinite(r.hold_until) && r.hold_until > from_s - 1e-9) {
          r.hold_until += d;  // standing there at from_s: it stands d longer
        }
        // (A reservation over before from_s is not extended: a robot that
        // stood docked in a bay until its transport, d later, would stand
        // there again in the re-timed plan while others' approaches come.)
      }
      trim_history(moved, now_s);
      return moved;
    };
    auto conflict = [&](const std::vector<planner::Reservation>& moved) -> std::optional<std::string> {
      for (const auto& r : moved)
        if (auto c = table_.first_conflict(r, id))
          return r.label + " meets job " + c->job_id + "'s " + c->label + " at t=" + seconds(c->time) +
                 (c->permanent ? " s, whatever the delay" : " s");
      return std::nullopt;
    };
    auto clear = [&](const std::vector<planner::Reservation>& moved) { return !conflict(moved); };
    // Prefer a delay that stays clear when this job, or the job it is placed
    // next to, runs up to kSlack later still: every step of a job ends a
    // little late, and a delay chosen
    // flush against another job's motion (e.g. passing right behind a pair
    // that is about to leave a bay) has no clear re-timing at all once either
    // job is a few tenths of a second later (the 3-pair run: job 3's transport
    // 0.67 s late after job 1's return had been re-timed to pass behind it).
    // Only the first kSlackSearch seconds after the first clear delay are
    // searched for one with slack; else the first clear delay is taken.
    std::optional<double> first_clear;
    for (double d = delay_s; d <= delay_s + kMaxExtraWait + 1e-9; d += step) {
      if (first_clear && d > *first_clear + kSlackSearch + 1e-9) break;
      std::vector<planner::Reservation> moved = moved_by(d);
      if (!clear(moved)) continue;
      if (!first_clear) first_clear = d;
      bool robust = true;
      for (double s = -kSlack; s <= kSlack + 1e-9 && robust; s += step)
        if (std::abs(s) > 1e-9 && !clear(moved_by(d + s))) robust = false;
      if (robust) return commit_retimed(id, moved, d);
    }
    if (first_clear) return commit_retimed(id, moved_by(*first_clear), *first_clear);
    Retimed out;
    out.status = Retimed::Status::blocked;
    out.reason = "no delay up to " + seconds(delay_s + kMaxExtraWait) + " s is clear: " +
                 conflict(moved_by(delay_s)).value_or("(a conflict that went)");
    out.reason += commit_held(id, base, from_s, now_s);
    return out;
  }

  // A held step's robots (and its car) stand where the plan has them at
  // from_s until a re-timing is clear: they are reserved there from now_s
  // for good in place of the job's reservations, so that plans made
  // meanwhile keep clear of them. (Unreserved, a 3-pair run's held transport
  // had its robots docked in the entry bay while a new job's approach was
  // planned through them: a robot-robot contact.) If another job's motion
  // already committed passes there, they cannot be (the engine does not
  // re-time that job): the old reservations stay, and the reason says so.
  std::string commit_held(const std::string& id, const std::vector<planner::Reservation>& base, double from_s,
                          double now_s) {
    std::vector<planner::Reservation> hold;
    for (const auto& r : base) {
      if (r.trajectory.empty() || r.begin() > from_s + 1e-9 || r.end() < from_s - 1e-9) continue;
      planner::Reservation h = r;
      layout::TrajectorySample at;
      const layout::Pose2 p = layout::sample(r.trajectory, from_s).pose;
      at.t = now_s;
      at.x = p.x;
      at.y = p.y;
      at.theta = p.theta;
      h.trajectory.samples = {at};
      h.hold_from = now_s;
      h.hold_until = std::numeric_limits<double>::infinity();
      h.label = r.label + " (held)";
      hold.push_back(std::move(h));
    }
    if (auto c = replace_reservations(id, hold))
      return "; its robots' standing is not reserved: it meets job " + c->job_id + "'s " + c->label + " at t=" +
             seconds(c->time) + " s";
    return "; its robots are reserved where they stand until then";
  }

  // The job's reservations in the table become `next`, unless one of them
  // conflicts with another job's: then they stay as they were.
  std::optional<planner::Conflict> replace_reservations(const std::string& id,
                                                        const std::vector<planner::Reservation>& next) {
    std::vector<planner::Reservation> before;
    for (const auto& e : table_.entries())
      if (e.job_id == id) before.push_back(e);
    table_.release(id);
    auto c = table_.commit(next);
    if (c) (void)table_.commit(before);
    return c;
  }

  // What is over at now_s goes; what stands or moves at now_s starts there.
  static void trim_history(std::vector<planner::Reservation>& v, double now_s) {
    std::vector<planner::Reservation> out;
    out.reserve(v.size());
    for (auto& r : v) {
      auto& smp = r.trajectory.samples;
      if (smp.empty() || r.end() < now_s - 1e-9) continue;
      if (smp.back().t <= now_s) {  // standing at its last pose
        layout::TrajectorySample last = smp.back();
        last.t = now_s;
        smp = {last};
        r.hold_from = now_s;
      } else if (smp.front().t < now_s) {  // under way
        std::size_t k = 0;
        while (k + 1 < smp.size() && smp[k + 1].t <= now_s) ++k;
        smp.erase(smp.begin(), smp.begin() + static_cast<std::ptrdiff_t>(k));
        r.hold_from = smp.front().t;
      } else {
        r.hold_from = std::max(r.hold_from, now_s);
      }
      out.push_back(std::move(r));
    }
    v = std::move(out);
  }

  Retimed commit_retimed(const std::string& id, const std::vector<planner::Reservation>& moved, double d) {
    if (auto c = replace_reservations(id, moved))  // cannot happen (checked before); kept what was there
      return {Retimed::Status::blocked, 0, "commit met job " + c->job_id + "'s " + c->label};
    return {Retimed::Status::retimed, d, {}};
  }

  void set_parked(const std::string& slot, const std::optional<api::CarDims>& car) override {
    if (car) planner_.park_car(slot, car_spec(*car));
    else planner_.remove_car(slot);
  }

 private:
  /// The API gives a car's length, width and mass; wheelbase and track
  /// scale from the garage's largest car (layout::car_of_size).
  layout::CarSpec car_spec(const api::CarDims& c) const {
    return layout::car_of_size(layout_.max_car, c.length_m, c.width_m, c.mass_kg);
  }
  static layout::Pose2 to_layout(const api::Pose2& p) { return {p.x, p.y, p.theta}; }

  /// Longest extra wait retime() looks for beyond the delay it is asked for (s).
  static constexpr double kMaxExtraWait = 120.0;
  /// Relative lateness (s) a re-timed job should tolerate against its neighbours.
  static constexpr double kSlack = 2.0;
  /// How far beyond the first clear delay retime() looks for one with that slack (s).
  static constexpr double kSlackSearch = 10.0;

  layout::Layout layout_;
  planner::Planner planner_;
  planner::ReservationTable table_;
  /// Each committed job's reservations as planned (retime() moves from these).
  std::map<std::string, std::vector<planner::Reservation>> planned_;
};
}  // namespace

std::unique_ptr<JobPlanner> make_planner_adapter(const layout::Layout& garage, const PlannerAdapterOptions& options) {
  return std::make_unique<PlannerAdapter>(garage, options);
}

}  // namespace icart::server
