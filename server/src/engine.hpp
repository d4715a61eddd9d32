#pragma once
// The job engine: admission with group commit, the scheduler, the job state
// machine, robot bookkeeping and restart recovery.
//
// Threads:
//  - submit() may be called from any thread. Submissions wait in a queue; a
//    committer thread writes every waiting submission in ONE transaction
//    (group commit) and answers each only after that transaction is durable.
//  - Everything else runs on the engine strand (one logical thread): robot
//    messages, scheduling, state transitions (each one transaction with its
//    job_events row).
//  - plan() runs on a dedicated planner thread, one job at a time.
#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/asio/thread_pool.hpp>

#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "event_hub.hpp"
#include "job_cache.hpp"
#include "garage_model.hpp"
#include "icart/api/robot_protocol.hpp"
#include "icart/db/store.hpp"
#include "icart/server/job_planner.hpp"
#include "metrics.hpp"

namespace icart::server {

/// An answer to an API call: HTTP status and JSON body.
using Reply = std::function<void(int status, std::string body)>;

/// The engine's handle on one connected robot (implemented by the gateway).
class RobotLink {
 public:
  virtual ~RobotLink() = default;
  /// Queues a message; never blocks. Thread-safe.
  virtual void send(const api::robot::Message& m) = 0;
  /// Closes the session (the engine then gets robot_offline).
  virtual void close(const std::string& reason) = 0;
};

struct EngineOptions {
  std::size_t max_batch = 4096;                  ///< submissions per transaction
  std::size_t max_pending = 20000;               ///< waiting submissions before 503
  std::chrono::milliseconds park_max_wait{120000};  ///< a park older than this goes first
  double plan_time_limit_s = 10.0;
  /// Send each step at its planned start on the plan clock (what the
  /// reservations of other pairs assume). false: send it as soon as the
  /// previous step completed (single pair, or test robots that finish steps
  /// instantly).
  bool dispatch_at_plan_time = true;
  /// The plan clock follows the largest clock_s the robots report (e.g. the
  /// simulator's time in lockstep) instead of the server's wall clock.
  bool robot_clock = false;
  /// robot_clock: a step is sent as soon as it may go, with its start
  /// (start_s) at least this far ahead of the robots' clock.
  double start_lead_s = 0.25;
  /// A plan blocked by other jobs (PlanOutput::Status::blocked) puts the job
  /// back in the queue; it is planned again when another job releases its
  /// reservations or lifts its waiting car, or after a back-off (this, doubled
  /// each time, at most replan_backoff_max). It fails after replan_max_tries
  /// blocked plans or replan_max_wait since its first one.
  std::chrono::milliseconds replan_backoff{1000};
  std::chrono::milliseconds replan_backoff_max{30000};
  int replan_max_tries = 20;
  std::chrono::milliseconds replan_max_wait{600000};
};

class Engine {
 public:
  Engine(boost::asio::io_context& io, db::Store& store, const GarageModel& garage,
         JobPlanner& planner, EventHub& hub, Metrics& metrics, JobCache& cache,
         EngineOptions options = {});
  ~Engine();

  /// Restart recovery (synchronous; call before serving), then starts the
  /// committer thread.
  void start();
  /// Finishes the transaction in progress, answers 503 to what still waits,
  /// waits for the planner thread.
  void stop();

  /// Admits a syntactically valid request: garage checks, then group commit.
  void submit(api::JobRequest req, Reply reply);
  /// 200 with the job once its cancel is recorded; 404 for no such job; 409
  /// job_finished for a job that has ended, as its stored record says (also
  /// when the engine still held it under way); 500 if the write failed.
  void cancel(std::int64_t job_id, Reply reply);
  /// POST /api/v1/vehicles/{plate}/clear: an operator moved a stranded car by
  /// hand, out of the garage (no slot) or into `slot`. It stops being an
  /// obstacle; the vehicle becomes retrieved, or parked in the slot.
  void clear_stranded(std::string plate, std::optional<std::string> slot, Reply reply);

  // Robot gateway (any thread).
  void robot_online(const std::string& id, const std::string& link_address,
                    std::shared_ptr<RobotLink> link);
  /// A message from `link`, robot `id`'s session. Taken only from the
  /// robot's current session, and a message about a job only from its
  /// leader or follower, about the step it was sent (job_message_refusal);
  /// anything else is refused, counted and logged, and changes nothing.
  void robot_message(const std::string& id, api::robot::Message m, const RobotLink* link);
  /// `link` is the session that ended: a stale session (replaced by a newer
  /// one for the same robot) changes nothing.
  void robot_offline(const std::string& id, const std::string& reason, bool dead,
                     const RobotLink* link);

  /// GET /api/v1/jobs/{id}/plan: the planned paths of a job under way (its
  /// plan is kept from planning to its end); 404 otherwise. Any thread.
  void plan(std::int64_t job_id, Reply reply);

  /// Snapshot for GET /api/v1/robots (thread-safe).
  std::vector<api::RobotView> robots() const;
  /// True once start() ran and until stop().
  bool running() const { return running_; }
  std::size_t pending_submissions() const;

 private:
  struct Pending {
    api::JobRequest req;
    Reply reply;
  };
  struct RobotRt {
    api::RobotView view;
    std::string link_address;
    std::shared_ptr<RobotLink> link;
    std::int64_t last_pose_saved_ms = 0;
    mutable api::Pose2 published_pose;  ///< the pose of the last robot event
  };
  struct JobRt {
    api::JobView view;
    std::optional<PlanOutput> plan;
    std::string step_id;
    std::set<std::string> sent_to;          ///< robots the step went to
    std::set<std::string> waiting;          ///< robots yet to complete the step
    std::map<std::string, double> fraction; ///< per-robot progress of the step
    double saved_progress = 0;
    std::shared_ptr<boost::asio::steady_timer> step_timer;  ///< delayed dispatch
    double step_t0 = 0;     ///< the current step's planned instant (plan clock)
    double step_start = 0;  ///< when it starts: step_t0 + delay_s
    double delay_s = 0;     ///< how far the job runs behind its plan (only grows)
    double reserved_delay_s = 0;  ///< the delay its reservations were re-timed to
    int retimes = 0;        ///< re-timing requests for the current step
    /// The planner found no clear re-timing for the current step: it is held
    /// (the robots at rest) and the re-timing is asked again until one is.
    int held_tries = 0;
    int blocked_plans = 0;  ///< plans blocked by other jobs so far
    std::chrono::steady_clock::time_point first_blocked{};
    std::chrono::steady_clock::time_point not_before{};  ///< back-off: not planned before
  };

  void committer_loop();
  void commit_batch(std::vector<Pending>& batch);
  bool admit_one(db::Tx& tx, const api::JobRequest& q, api::JobView& out, int& status,
                 std::string& body);

  // strand-only
  void on_admitted(std::vector<api::JobView> jobs);
  void schedule();
  void start_planning(JobRt& j, const std::string& slot, const std::string& leader,
                      const std::string& follower);
  void on_planned(std::int64_t id, PlanOutput out);
  /// The plan was blocked by other jobs: back to the queue, or failed past the bounds.
  void on_blocked(JobRt& j, const PlanOutput& out);
  /// Something that held the way moved on: blocked jobs may be planned at once.
  void wake_blocked();
  /// Another unfinished retrieve (past queued) delivers to this retrieve's exit bay.
  bool exit_bay_busy(const JobRt& j) const;
  void dispatch_step(JobRt& j);
  /// Why a message about a job is not taken from `robot` (nothing: it is).
  std::optional<RobotRefusal> job_message_refusal(const std::string& robot, const api::robot::Message& m) const;
  void refuse(const std::string& robot, RobotRefusal why, const api::robot::Message& m);
  void take_robot_message(const std::string& id, const api::robot::Message& m);
  void on_stopped(const std::string& robot, const api::robot::Stopped& m);
  void on_step_completed(const std::string& robot, const api::robot::StepCompleted& m);
  void on_step_progress(const std::string& robot, const api::robot::StepProgress& m);
  void on_state(const std::string& robot, const api::robot::StateReport& m);
  bool transition(JobRt& j, api::JobState to, const std::string& reason,
                  const std::function<void(db::Tx&)>& extra = {});
  void end_job(JobRt& j, api::JobState to, const std::string& reason, const std::string& stop_cause);
  void requeue(JobRt& j, const std::string& reason);
  /// The answer to a cancel of a job that is not under way: 404 or 409, from its record.
  void refuse_cancel(std::int64_t id, const Reply& reply);
  /// The answer to a cancel whose transition was not written.
  void cancel_not_recorded(std::int64_t id, const Reply& reply);
  void apply_release(db::Tx& tx, const JobRt& j);
  void apply_done(db::Tx& tx, const JobRt& j);
  void free_robot(const std::string& id, bool stopped);
  double planned_instant(const JobRt& j, api::robot::StepKind kind) const;
  double earliest_start() const;
  void time_step(JobRt& j);
  void send_step(std::int64_t id, const std::string& step_id);
  void planner_release(std::int64_t id);
  void planner_parked(const std::string& slot, std::optional<api::CarDims> car);
  double plan_now() const;
  void publish_job(const JobRt& j);
  void publish_robot(const RobotRt& r);
  void recover();
  struct Stranded;
  /// The job ends (or is failed at restart) while its car is lifted: where
  /// the car is left, to keep as an obstacle for later plans (nothing if it
  /// is still in its slot, where the planner has it).
  std::optional<Stranded> stranded_at(const JobRt& j, api::JobState was) const;
  /// Keeps it (in memory; the caller wrote it in the job's transaction).
  void keep_stranded(const std::string& plate, const Stranded& c);
  static db::StrandedRow stranded_row(const std::string& plate, const Stranded& c);
  /// The car between the job's two robots as they report themselves
  /// (odometry): where a park's pair set it down when the lower completes,
  /// where a stranded car was left.
  std::optional<api::Pose2> car_between_robots(const JobRt& j) const;
  /// Where a retrieve's car is picked up: the position recorded at its park
  /// (car_between_robots), or the slot's centre if none is recorded or it is
  /// implausibly far from the centre (kMaxSetDownOffset_m, kMaxSetDownTurn_rad).
  /// A car parked 4 cm and 0.8 deg off its slot's centre (the 2-pair
  /// benchmark) put a robot docked on the centre 5.8 cm from its place under
  /// the car, outside what its lifter takes.
  api::Pose2 retrieve_pickup(const std::string& plate, const std::string& slot, const api::Pose2& centre) const;
  static constexpr double kMaxSetDownOffset_m = 0.3;
  static constexpr double kMaxSetDownTurn_rad = 0.1;

  boost::asio::io_context& io_;
  boost::asio::strand<boost::asio::io_context::executor_type> strand_;
  db::Store& store_;
  const GarageModel& garage_;
  JobPlanner& planner_;
  EventHub& hub_;
  Metrics& metrics_;
  JobCache& cache_;
  EngineOptions opt_;
  std::chrono::steady_clock::time_point epoch_ = std::chrono::steady_clock::now();
  double robot_clock_s_ = 0;  ///< strand-only; robot_clock mode
  void advance_robot_clock(double t);

  // submissions
  mutable std::mutex qmu_;
  std::condition_variable qcv_;
  std::vector<Pending> queue_;
  bool stopping_ = false;
  std::thread committer_;
  std::atomic<bool> running_{false};

  // strand state
  std::map<std::int64_t, JobRt> active_;
  std::deque<std::int64_t> retrieve_q_, park_q_;
  bool planning_busy_ = false;
  boost::asio::steady_timer retry_timer_{strand_};  ///< the next blocked job's back-off end
  boost::asio::thread_pool planner_pool_{1};

  /// Cars left stranded (plate -> where), obstacles for every later plan;
  /// their pose follows the pair still holding them while it reports lifted.
  struct Stranded {
    api::CarDims car;
    api::Pose2 pose;
    std::string leader, follower;
    std::int64_t job_id = 0;
  };
  /// Kept in the store too (db::StrandedRow), reloaded at start; cleared by an operator.
  std::map<std::string, Stranded> stranded_;  ///< strand-only

  mutable std::mutex rmu_;  ///< guards robots_ (written on the strand, read anywhere)
  std::map<std::string, RobotRt> robots_;
};

}  // namespace icart::server
