#pragma once
// Space-time reservations: every dispatched trajectory keeps the footprint it sweeps,
// and when, so that later plans stay clear of it.
#include <optional>
#include <string>
#include <vector>

#include "icart/layout/geometry.hpp"
#include "icart/layout/trajectory.hpp"

namespace icart::planner {

/// One reserved motion: a footprint (boxes in the body frame of the trajectory's pose)
/// following `trajectory`. It is held at the first pose from `hold_from` until the
/// trajectory starts, and at the last pose from its end until `hold_until` (may be +inf).
struct Reservation {
  std::string job_id;
  std::string label;  ///< e.g. "R1 approach", "transport", "car at slot A03"
  layout::Trajectory trajectory;
  std::vector<layout::Box> footprint;
  double hold_from = 0.0;
  double hold_until = 0.0;
  /// First and last instant this reservation covers.
  double begin() const;
  double end() const;
  /// Footprint boxes in the world at time t (empty outside [begin, end]).
  std::vector<layout::Box> at(double t) const;
};

/// Where and when two reservations meet.
struct Conflict {
  std::string job_id;  ///< owner of the reservation that is in the way
  std::string label;
  double time = 0.0;  ///< when the candidate is in the way
  /// Delaying the candidate cannot resolve it: the candidate is waiting at its first pose
  /// then (its hold_from stays, so it waits there in every later timing too), or it meets
  /// the last pose of a reservation held for good while that one stands there for good (or
  /// the candidate too stands still for good there): later, they are still there.
  bool permanent = false;
};

/// The set of reservations of all committed jobs. Not thread-safe: the owner serialises
/// planning and commits. Overlap is judged by sampling both motions every `check_dt`
/// seconds with footprints grown by `margin` (defaults cover two robots at 1 m/s).
///
/// Time clearance. Jobs run late (each step ends a few tenths of a second late, a lift or a
/// lower may take longer than the plan keeps for it), and the server then moves a job's reservations
/// later as a whole (trajectories and finite holds later, hold_from kept). A check with a
/// `time_clearance` of c seconds finds every conflict the candidate would have with any
/// other reservation moved that way by any s in [-c, +c] (so: either job up to c seconds
/// later than the other): the candidate's footprint at t is checked against the other's
/// trajectory anywhere in [t - c, t + c] (its first / last pose outside its motion),
/// while the other is present (from its hold_from to c after its hold_until). While the
/// candidate waits at its first pose before its trajectory starts, it is checked at the
/// same instant only: it stands there anyway (since before its hold_from), so another
/// motion's timing cannot make or avoid that overlap; the clearance applies once it moves.
/// commit() checks with no clearance (an exact overlap only); the planner plans new jobs
/// with PlannerOptions::time_clearance (default 2 s).
class ReservationTable {
 public:
  /// Time step (s) and footprint margin (m) used in every check.
  explicit ReservationTable(double check_dt = 0.1, double margin = 0.15);
  /// Adds the reservations of a job unless one of them conflicts with what is already
  /// reserved; returns the first conflict (and adds nothing) in that case.
  [[nodiscard]] std::optional<Conflict> commit(const std::vector<Reservation>& job);
  /// Removes every reservation of `job_id` (job done, cancelled or failed); returns how many.
  std::size_t release(const std::string& job_id);
  /// First conflict of `candidate` with any reservation (optionally ignoring one job),
  /// with `time_clearance` seconds of slack either way (see above; 0: the same instant).
  /// Throws std::invalid_argument for a negative or non-finite clearance.
  std::optional<Conflict> first_conflict(const Reservation& candidate, const std::string& ignore_job = {},
                                         double time_clearance = 0.0) const;
  const std::vector<Reservation>& entries() const { return entries_; }
  double check_dt() const { return dt_; }
  double margin() const { return margin_; }

 private:
  double dt_, margin_;
  std::vector<Reservation> entries_;
};

}  // namespace icart::planner
