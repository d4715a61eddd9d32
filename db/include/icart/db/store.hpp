#pragma once
// The SQLite store of the garage server.
//
// - WAL journal, foreign keys on, a busy timeout, synchronous=FULL: a
//   transaction that returned from commit is on disk.
// - A schema version (PRAGMA user_version) with migrations applied in order
//   at open, each in its own transaction (see docs/server.md for the list).
// - Every write is one transaction (Store::write); a job's state change and
//   its job_events row are written together (Tx::set_job_state).
// - Thread-safe: one write connection and one read connection, each behind
//   its own mutex; WAL lets reads proceed while a write commits. WAL
//   checkpoints run on a background thread so no commit pays for them, and
//   the WAL stays bounded under any load (Options::wal_limit_bytes).
// SQLite types never appear here.
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "icart/api/messages.hpp"

namespace icart::db {

/// Latest schema version this build knows.
inline constexpr int kSchemaVersion = 8;

/// The WAL size (bytes) at which the store empties it (Store::Options::wal_limit_bytes):
/// 4 MiB, about a thousand 4 KiB pages, a hundred or so commits of a job submission.
inline constexpr std::int64_t kWalLimitBytes = std::int64_t{4} << 20;

/// An SQLite failure or a misuse of the store (e.g. an invalid transition).
class StoreError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct SlotRow {
  std::string id;
  api::Pose2 pose;
  double length_m = 0, width_m = 0;
  api::SlotState state = api::SlotState::free;
  std::string plate;
  std::int64_t job_id = 0;
};

struct BayRow {
  std::string id;
  std::string kind;  ///< entry, exit, both
  api::Pose2 pose;
};

/// An API token as stored: never its secret, only (elsewhere) its SHA-256.
struct TokenRow {
  std::int64_t id = 0;
  std::string role;
  std::string label;
  std::int64_t created_ms = 0;
  std::optional<std::int64_t> expires_ms;  ///< ms since the epoch; nothing: never expires
};

struct RobotRow {
  std::string id;
  api::Pose2 last_pose;
  std::int64_t last_seen_ms = 0;
  bool has_secret = false;
};

/// One telemetry sample of a job's transport (see api::robot::Telemetry).
struct TelemetryRow {
  std::string robot;
  std::string role;   ///< leader or follower
  double clock_s = 0;
  double fx = 0, fy = 0, mz = 0;
  double x = 0, y = 0, theta = 0;  ///< leader: its reference r; follower: its estimate x_ef
};

/// A car left where a job stopped while it was lifted (vehicle state
/// stranded): an obstacle for every plan until an operator clears it.
struct StrandedRow {
  std::string plate;
  std::optional<api::Pose2> pose;  ///< its centre; unknown for cars stranded before schema 5
  api::CarDims car;
  std::string leader, follower;    ///< the pair that held it (its pose follows them while lifted)
  std::int64_t job_id = 0;
  std::int64_t since_ms = 0;       ///< 0 when writing: now
};

struct JobFilter {
  std::optional<api::JobState> state;
  std::optional<std::string> plate;
  std::int64_t after_id = 0;  ///< cursor: jobs with id > after_id, ascending
  int limit = 50;
};

/// Milliseconds since the Unix epoch.
std::int64_t now_ms();

class Store;

/// The operations of one write transaction; only valid inside Store::write.
class Tx {
 public:
  std::optional<api::VehicleView> vehicle(const std::string& plate);
  std::optional<SlotRow> slot(const std::string& id);
  std::optional<api::JobView> job(std::int64_t id);
  /// Id of an unfinished job that targets this slot, 0 if none.
  std::int64_t active_job_for_slot(const std::string& slot);
  /// Id of an unfinished job for this plate, 0 if none.
  std::int64_t active_job_for_plate(const std::string& plate);

  /// Inserts a job in state queued with its creation event; returns its id.
  std::int64_t insert_job(const api::JobView& j);
  /// Changes a job's state and records the event. Throws StoreError if the
  /// job is not in `from` or the transition is not allowed.
  void set_job_state(std::int64_t id, api::JobState from, api::JobState to,
                     const std::string& reason);
  void set_job_assignment(std::int64_t id, const std::string& slot, const std::string& leader,
                          const std::string& follower);
  void set_job_progress(std::int64_t id, double progress);
  /// Writes every field, position included (none: NULL).
  void put_vehicle(const api::VehicleView& v);
  void delete_vehicle(const std::string& plate);
  /// Records (or moves) a stranded car.
  void put_stranded(const StrandedRow& c);
  std::optional<StrandedRow> stranded(const std::string& plate);
  /// Forgets a stranded car; false if there was none for the plate.
  bool delete_stranded(const std::string& plate);
  /// Nested savepoint, so one bad item of a batch can be undone alone.
  void savepoint();
  void release_savepoint();
  void rollback_savepoint();
  void set_slot(const std::string& id, api::SlotState state, const std::string& plate,
                std::int64_t job_id);
  void put_robot_secret(const std::string& id, const std::string& secret);
  /// Stores a token's hash, created now and expiring lifetime_ms later (nothing: never);
  /// returns its id. Throws StoreError for an unknown role or a lifetime <= 0.
  std::int64_t add_token(const std::string& token_hash, const std::string& role, const std::string& label,
                         std::optional<std::int64_t> lifetime_ms = std::nullopt);
  /// Forgets a token (revocation); false if there is none with this id.
  bool delete_token(std::int64_t id);

 private:
  friend class Store;
  explicit Tx(void* conn) : conn_(conn) {}
  void* conn_;
};

class Store {
 public:
  struct Options {
    int target_version = kSchemaVersion;  ///< lower only in migration tests
    int busy_timeout_ms = 5000;
    /// WAL checkpoints run on a background thread at this period (PASSIVE,
    /// own connection), not inside commits; 0 leaves SQLite's automatic
    /// checkpoint in the committing transaction.
    int checkpoint_interval_ms = 1000;
    /// With the background thread: once a commit leaves at least this much in
    /// the WAL, the write turn after it goes to that thread, which copies the
    /// WAL into the database and truncates it (TRUNCATE) before any other
    /// write. A PASSIVE checkpoint alone never lets the WAL start over while
    /// writes keep coming. So the WAL holds less than this plus one
    /// transaction; more only while a reader outside this store keeps an old
    /// snapshot past the checkpoint's short wait: it is then tried again once
    /// the WAL has grown by this much more. The writer also keeps a WAL that
    /// starts over after a PASSIVE checkpoint to this size (journal_size_limit).
    std::int64_t wal_limit_bytes = kWalLimitBytes;
  };

  /// Opens (creating if needed) and migrates. Throws StoreError.
  explicit Store(const std::string& path);
  Store(const std::string& path, Options options);
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  [[nodiscard]] int schema_version() const;

  /// Runs fn inside BEGIN IMMEDIATE ... COMMIT; rolls back and rethrows if fn
  /// throws. Returns once the commit is durable.
  void write(const std::function<void(Tx&)>& fn);

  /// Loads the garage definition: inserts new slots and bays, updates the
  /// geometry of existing ones and keeps their state.
  void sync_garage(const std::string& name, const std::vector<SlotRow>& slots,
                   const std::vector<BayRow>& bays);

  // ---- reads (read connection) ----
  std::optional<api::JobView> job(std::int64_t id);
  std::vector<api::JobEventView> job_events(std::int64_t id);
  std::vector<api::JobView> jobs(const JobFilter& f);
  /// Every job not in a terminal state, oldest first.
  std::vector<api::JobView> unfinished_jobs();
  std::vector<SlotRow> slots();
  std::vector<BayRow> bays();
  std::optional<api::VehicleView> vehicle(const std::string& plate);
  /// The records of several cars (nothing where there is none), in one go:
  /// the read connection is taken once, not once per car.
  std::vector<std::optional<api::VehicleView>> vehicles(const std::vector<std::string>& plates);
  std::optional<TokenRow> find_token(const std::string& token_hash);
  std::optional<TokenRow> token(std::int64_t id);
  /// Every token, by id.
  std::vector<TokenRow> tokens();
  std::optional<std::string> robot_secret(const std::string& id);
  std::vector<RobotRow> robots();
  /// Every stranded car, oldest first.
  std::vector<StrandedRow> stranded_cars();
  /// Counts of jobs by state (all states present, 0 if none).
  std::vector<std::pair<api::JobState, std::int64_t>> job_counts();

  /// Stores telemetry of a job's robot in one transaction, keeping at most
  /// max_rows per job and robot (what is beyond is dropped) and one row per
  /// clock_s (a repeated sample is ignored). Returns how many rows were added.
  std::size_t add_telemetry(std::int64_t job_id, const std::string& robot, const std::string& role,
                            const std::vector<TelemetryRow>& samples, std::size_t max_rows);
  /// A job's telemetry, by robot then clock_s.
  std::vector<TelemetryRow> telemetry(std::int64_t job_id);

  /// Last pose a robot reported (for restart recovery); one small transaction.
  void note_robot_pose(const std::string& id, const api::Pose2& pose);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace icart::db
