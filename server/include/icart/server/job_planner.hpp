#pragma once
// The server's port to motion planning. The scheduler is given a JobPlanner;
// the production adapter (make_planner_adapter) plans through icart::planner.
// Nothing here names a planning library type.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "icart/api/messages.hpp"
#include "icart/api/robot_protocol.hpp"

namespace icart::server {

/// A car standing where the planner's slots do not say (stranded: its job
/// stopped while the car was lifted), an obstacle for every part of a job.
struct CarObstacle {
  api::CarDims car;
  api::Pose2 pose;  ///< its centre, theta along its long axis
};

/// Everything needed to plan one job for one robot pair.
struct PlanInput {
  std::int64_t job_id = 0;
  api::JobKind kind = api::JobKind::park;
  std::string slot_id;       ///< target slot (park) or the car's slot (retrieve)
  std::string bay_id;        ///< entry bay (park) or exit bay (retrieve)
  std::string leader_id, follower_id;
  api::CarDims car;
  api::Pose2 car_pickup;     ///< car pose now (bay for park, slot for retrieve)
  api::Pose2 car_dropoff;    ///< car pose at the end (slot for park, bay for retrieve)
  api::Pose2 leader_start;   ///< where the robots report they are
  api::Pose2 follower_start;
  api::Pose2 leader_home;    ///< where they go back to after the job
  api::Pose2 follower_home;
  /// Idle robots of other pairs, to be treated as standing obstacles.
  std::vector<api::Pose2> standing_robots;
  /// Cars outside the slots (stranded), to be treated as standing obstacles.
  std::vector<CarObstacle> extra_cars;
  /// Cars of other jobs waiting to be moved by them (a park's car in its
  /// entry bay until its pair lifts it): obstacles now, gone once their job
  /// has taken them, so a plan they block is `blocked`, not impossible.
  std::vector<CarObstacle> waiting_cars;
  /// Now on the plan clock (s since the engine started); robots may leave from then.
  double start_time_s = 0.0;
  double time_limit_s = 5.0; ///< planning time bound (all segments together)
};

/// The trajectories of one job, as plain samples (robot-protocol types).
/// Sample times are on the plan clock (the engine sends each step relative to
/// its planned instant, common to both robots; docs/server.md, step timing).
struct PlanOutput {
  /// blocked: no plan now, but one without the other jobs' reservations and
  /// waiting cars: the way is taken, not impossible; planning again once they
  /// have moved on may succeed. The others: the job cannot be planned as the
  /// garage stands (static obstacles, parked and stranded cars, idle robots).
  enum class Status { ok, no_path, timeout, invalid_input, blocked };
  Status status = Status::invalid_input;
  std::string reason;        ///< for anything but ok
  std::vector<api::robot::Sample> leader_approach, follower_approach;
  std::vector<api::robot::Sample> leader_dock, follower_dock;
  std::vector<api::robot::Sample> transport;  ///< carried assembly, sent to the leader
  std::vector<api::robot::Sample> leader_return, follower_return;
  api::Pose2 leader_dock_offset, follower_dock_offset;  ///< in the car frame
};

std::string_view to_string(PlanOutput::Status s);

/// What JobPlanner::retime did.
struct Retimed {
  enum class Status {
    unsupported,  ///< this planner cannot re-time (or has no plan of the job)
    retimed,      ///< the job's reservations now run delay_s behind their plan
    blocked,      ///< no clear delay yet: the way is taken (reason says by what)
  };
  Status status = Status::unsupported;
  double delay_s = 0;  ///< retimed: the delay now reserved, at least the one asked
  std::string reason;  ///< blocked: what is in the way, for the log
};

/// Plans whole jobs. Every call comes from one worker thread, one at a time,
/// so an implementation may keep state (reservations of dispatched jobs,
/// parked cars) without locking.
class JobPlanner {
 public:
  virtual ~JobPlanner() = default;
  /// May block for up to input.time_limit_s. A found plan is kept (its space
  /// reserved) until release(job_id).
  virtual PlanOutput plan(const PlanInput& input) = 0;
  /// The job ended or is re-planned: free what its plan reserved.
  virtual void release(std::int64_t job_id) = 0;
  /// A car now stands in `slot` (car set) or the slot is empty (car unset).
  virtual void set_parked(const std::string& slot, const std::optional<api::CarDims>& car) = 0;
  /// The job runs `delay_s` behind its plan from plan time `from_s` on: move
  /// what it reserved from then on later by delay_s, or by more if that is
  /// what keeps it clear of every other job's reservations (its robots stand
  /// where they are, at from_s's poses, meanwhile). If no such delay is
  /// found the reservations stay as they are (see Retimed). The default
  /// cannot re-time.
  virtual Retimed retime(std::int64_t job_id, double from_s, double delay_s) {
    (void)job_id;
    (void)from_s;
    (void)delay_s;
    return {};
  }
};

}  // namespace icart::server
