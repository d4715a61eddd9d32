#pragma once
// Collision-free, time-parameterised plans for a robot pair's job (docs/planner.md).
#include <array>
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "icart/layout/layout.hpp"
#include "icart/layout/trajectory.hpp"
#include "icart/planner/reservations.hpp"

namespace icart::planner {

/// Outcome of planning a job.
enum class Status {
  Found,         ///< every segment planned, validated and clear of the reservations
  NoPath,        ///< a segment has no path (see JobPlan::failed_part / failed_robot)
  InvalidStart,  ///< a start is in collision or outside the garage, or there is no car to fetch
  InvalidGoal,   ///< a goal is in collision, outside the garage, occupied or unknown
  Timeout,       ///< the deadline passed first
};

/// The parts of a job, in order.
enum class Part { None, Approach, Transport, Return };

/// What the job does with the car.
enum class JobKind {
  Park,      ///< from an entry bay into a slot
  Retrieve,  ///< from a slot to an exit bay
};

/// Name of a status / part, for logs and JSON ("found", "no_path", ...).
const char* to_string(Status s);
const char* to_string(Part p);

/// One robot of the chosen pair: where it is now and where it goes afterwards.
struct RobotStart {
  std::string id;
  layout::Pose2 pose;
  layout::Pose2 home;
};

/// A car standing outside the slots the planner tracks (stranded in an aisle, waiting on
/// another bay, ...): a static obstacle for every part of the job.
struct CarObstacle {
  layout::CarSpec car;  ///< its size (length and width are used; any size > 0)
  layout::Pose2 pose;   ///< its centre, theta along its long axis
};

/// A job to plan.
struct JobRequest {
  std::string job_id;
  JobKind kind = JobKind::Park;
  std::string slot_id;
  std::string bay_id;
  layout::CarSpec car;                    ///< this car's size (must fit the layout's max_car)
  /// The car's measured pose where it is picked up (default: the bay's pose
  /// for a park, the slot's for a retrieve). A retrieve's car stays an
  /// obstacle of other plans at its slot's centre (park_car).
  std::optional<layout::Pose2> car_pose;
  std::array<RobotStart, 2> robots;
  double start_time = 0.0;  ///< s, on the reservation clock: the robots may leave from then on
  /// Idle robots of other pairs: static obstacles kept clear by the ReservationTable's margin
  /// (their next job's start is checked with it), not only the safety margin; one standing
  /// closer than that to a place this job must reach is kept clear by the safety margin only.
  std::vector<layout::Pose2> standing_robots;
  std::vector<CarObstacle> extra_cars;         ///< cars outside the slots (static obstacles)
  std::chrono::steady_clock::time_point deadline;  ///< planning must end by then
};

/// Per-segment figures (the icart-plan summary).
struct SegmentReport {
  Part part = Part::None;
  std::string robot_id;  ///< empty for the transport
  double length_m = 0.0;
  double duration_s = 0.0;
  double wait_s = 0.0;  ///< time spent waiting for reserved motions to pass
  double planning_ms = 0.0;
  std::uint64_t collision_checks = 0;
  std::string method;  ///< "lattice", "rrtconnect" or "rrtconnect-default"
};

/// Where a robot's approach trajectory (RobotPlan::approach) turns into its dock: the index
/// of the last sample at least `insertion` from its end (the pre-dock pose, where it
/// stops). The server sends samples [0, k] as the approach step and [k, end) as the dock.
std::size_t dock_start_index(const layout::Trajectory& approach, double insertion);

/// The plan of one robot. `docked` is its pose during the transport: transport ⊕ dock_offset.
struct RobotPlan {
  std::string robot_id;
  int side = 0;                ///< +1 left of the car's heading, -1 right
  layout::Pose2 dock_offset;   ///< the robot's docked pose in the car frame
  /// From its pose to the pre-dock pose, then straight sideways in. The dock is one step
  /// for both robots (the server sends it once both stand at their pre-dock poses), so
  /// the robot that gets there first stands there until its partner's dock starts.
  layout::Trajectory approach;
  layout::Trajectory docked;   ///< follows the car during the transport
  layout::Trajectory ret;      ///< straight sideways out, then home
  std::vector<layout::Pose2> approach_path, return_path;  ///< the validated polylines
};

/// Result of Planner::plan_job. Trajectories are filled only when status == Found.
struct JobPlan {
  Status status = Status::NoPath;
  Part failed_part = Part::None;
  std::string failed_robot;
  std::string message;  ///< human-readable reason for a failure
  std::string job_id;
  std::array<RobotPlan, 2> robots;
  layout::Trajectory transport;  ///< car centre x_d(t), which the leader follows
  std::vector<layout::Pose2> transport_path;
  std::vector<SegmentReport> segments;
  std::vector<Reservation> reservations;  ///< to commit into the ReservationTable
  double planning_ms = 0.0;
  std::uint64_t collision_checks = 0;
  bool found() const { return status == Status::Found; }
};

/// Which geometric search the planner uses (the baselines exist for the benchmark).
enum class Method {
  Lattice,            ///< roadmap (SE(2) lattice, A*), shortcut; OMPL RRTConnect as fallback
  RrtConnectDefault,  ///< plain OMPL RRTConnect with its default range and resolution
  RrtConnect,         ///< OMPL RRTConnect with range 2 m and 0.05 m checks, shortcut (the fallback alone)
  Reference,          ///< exhaustive fine lattice (0.25 m, 32 headings) + shortcut: the length reference
};

/// Planner settings; the defaults are what the server should use.
struct PlannerOptions {
  Method method = Method::Lattice;
  double safety_margin = 0.05;        ///< every footprint grown by this in every check (m)
  double validation_step = 0.05;      ///< dense FCL check spacing: max footprint point travel (m)
  double lattice_resolution = 0.5;    ///< lattice cell (m)
  int lattice_headings = 16;
  double max_wait = 300.0;            ///< longest wait for reserved motions, per segment (s)
  double wait_step = 0.5;             ///< wait granularity (s)
  /// Time slack (s) every new plan keeps against other jobs' reservations: each segment
  /// (and what follows the transport: the car set down at its drop-off for good) stays clear
  /// of every committed reservation moved by up to this much either way, as the server's
  /// re-timing moves a late job (see ReservationTable). 2 s matches the slack the server's
  /// re-timing keeps. 0 places plans flush against other jobs' motions.
  double time_clearance = 2.0;
  /// The same within a job, a robot against its partner (s). The two robots' steps start
  /// together, but each may set off late by its own amount: a caster turn before a path
  /// (up to 1 s, half of it caught up), a step that reaches one agent later. With none, a
  /// robot that was planned to follow its partner 4 s behind touched it (2-pair benchmark).
  double partner_time_clearance = 1.0;
  /// Time (s) the plan keeps from both robots docked to the transport's start, for the lift
  /// and the hand-overs around it (the server sends a step once the one before has completed
  /// on both robots, with a start lead). The robots stand docked meanwhile: the approaches'
  /// reservations hold them there until the transport starts. 0: the transport starts as
  /// soon as both are docked.
  double lift_s = 2.0;
  /// Time (s) the plan keeps from the transport's end to the returns' start, for the
  /// transport's completion, the lower and the hand-overs; the transport's reservation holds
  /// the assembly at the drop-off meanwhile (and at least time_clearance in its wait search).
  double lower_s = 4.0;
  /// Entry and exit bays are for cars: a segment keeps out of every bay's footprint (a car
  /// may be set down there any time after the plan is made) except the job's own bay where
  /// it works there (a park's approaches and transport, a retrieve's transport and returns)
  /// and a bay it starts in. A goal reachable only through a bay is then NoPath for that
  /// part. false: bays are free space (the planner before; kept for comparison).
  bool bays_for_cars = true;
  double dt = 0.1;                    ///< trajectory sample step (s)
  double fallback_budget = 0.25;      ///< s of OMPL RRTConnect after the lattice found nothing
};

/// Plans jobs in one garage. Owns the collision worlds (static garage plus parked cars) and
/// the roadmap, which is built once and reused by every query. Not thread-safe: one
/// planning call at a time. Planning calls never throw for bad job data; they return a status.
class Planner {
 public:
  /// Builds the worlds and the roadmap (about 1 s for the 208-slot sample garage, 15 ms for the demo).
  explicit Planner(layout::Layout layout, PlannerOptions options = {});
  ~Planner();
  Planner(const Planner&) = delete;
  Planner& operator=(const Planner&) = delete;

  const layout::Layout& layout() const;
  const PlannerOptions& options() const;

  /// Records a parked car in a slot (replacing any); throws std::invalid_argument for an
  /// unknown slot or a car larger than the layout's max_car.
  void park_car(const std::string& slot_id, const layout::CarSpec& car);
  /// Records that the slot is empty now; throws std::invalid_argument for an unknown slot.
  void remove_car(const std::string& slot_id);
  /// The car parked in a slot, if any.
  std::optional<layout::CarSpec> car_in(const std::string& slot_id) const;

  /// Plans a job against the parked cars and `reservations` (which it does not change):
  /// two approaches, the transport, two returns, each validated by a dense FCL sweep and
  /// time-parameterised, waiting (or detouring) where other pairs have reserved the space.
  JobPlan plan_job(const JobRequest& request, const ReservationTable& reservations);

  /// True when the footprint boxes are clear of obstacles and parked cars (FCL, no margin).
  bool footprint_free(const std::vector<layout::Box>& boxes) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace icart::planner
