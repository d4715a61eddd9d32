#include "icart/db/store.hpp"

#include <sqlite3.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <unordered_map>

namespace icart::db {
namespace {

// Migrations, in order. Index i brings the schema from version i to i+1.
// Never edit a released migration: append a new one.
const char* const kMigrations[] = {
    // 1: the initial schema.
    R"sql(
CREATE TABLE garage(id INTEGER PRIMARY KEY CHECK (id = 1), name TEXT NOT NULL);
CREATE TABLE slots(
  id TEXT PRIMARY KEY, x REAL NOT NULL, y REAL NOT NULL, theta REAL NOT NULL,
  length_m REAL NOT NULL, width_m REAL NOT NULL,
  state TEXT NOT NULL DEFAULT 'free' CHECK (state IN ('free','reserved','occupied')),
  plate TEXT, job_id INTEGER);
CREATE TABLE bays(id TEXT PRIMARY KEY, kind TEXT NOT NULL CHECK (kind IN ('entry','exit','both')),
  x REAL NOT NULL, y REAL NOT NULL, theta REAL NOT NULL);
CREATE TABLE vehicles(
  plate TEXT PRIMARY KEY, state TEXT NOT NULL, slot TEXT REFERENCES slots(id),
  length_m REAL NOT NULL, width_m REAL NOT NULL, job_id INTEGER, updated_ms INTEGER NOT NULL);
CREATE TABLE robots(id TEXT PRIMARY KEY, secret TEXT, x REAL, y REAL, theta REAL,
  last_seen_ms INTEGER);
CREATE TABLE jobs(
  id INTEGER PRIMARY KEY AUTOINCREMENT, kind TEXT NOT NULL CHECK (kind IN ('park','retrieve')),
  plate TEXT NOT NULL, state TEXT NOT NULL, reason TEXT NOT NULL DEFAULT '',
  bay TEXT NOT NULL REFERENCES bays(id), slot TEXT REFERENCES slots(id),
  car_length_m REAL NOT NULL DEFAULT 0, car_width_m REAL NOT NULL DEFAULT 0,
  created_ms INTEGER NOT NULL, updated_ms INTEGER NOT NULL);
CREATE TABLE job_events(
  id INTEGER PRIMARY KEY AUTOINCREMENT, job_id INTEGER NOT NULL REFERENCES jobs(id),
  from_state TEXT, to_state TEXT NOT NULL, reason TEXT NOT NULL DEFAULT '', at_ms INTEGER NOT NULL);
CREATE TABLE api_tokens(
  id INTEGER PRIMARY KEY AUTOINCREMENT, token_hash TEXT NOT NULL UNIQUE,
  role TEXT NOT NULL CHECK (role IN ('viewer','operator','admin')), created_ms INTEGER NOT NULL);
CREATE INDEX jobs_state ON jobs(state);
)sql",
    // 2: robot pair and progress on jobs; indexes for per-plate and per-job lookups.
    R"sql(
ALTER TABLE jobs ADD COLUMN leader TEXT NOT NULL DEFAULT '';
ALTER TABLE jobs ADD COLUMN follower TEXT NOT NULL DEFAULT '';
ALTER TABLE jobs ADD COLUMN progress REAL NOT NULL DEFAULT 0;
CREATE INDEX jobs_plate ON jobs(plate);
CREATE INDEX job_events_job ON job_events(job_id);
)sql",
    // 3: token labels (who the token was issued to); per-slot job lookup.
    R"sql(
ALTER TABLE api_tokens ADD COLUMN label TEXT NOT NULL DEFAULT '';
CREATE INDEX jobs_slot ON jobs(slot);
)sql",
    // 4: transport telemetry (forces, reference / estimate), bounded per job and robot
    // by the writer (Store::add_telemetry); one row per robot and clock_s.
    R"sql(
CREATE TABLE job_telemetry(
  job_id INTEGER NOT NULL REFERENCES jobs(id), robot TEXT NOT NULL,
  role TEXT NOT NULL CHECK (role IN ('leader','follower')), clock_s REAL NOT NULL,
  fx REAL NOT NULL, fy REAL NOT NULL, mz REAL NOT NULL,
  x REAL NOT NULL, y REAL NOT NULL, theta REAL NOT NULL,
  PRIMARY KEY (job_id, robot, clock_s)) WITHOUT ROWID;
)sql",
    // 5: where each stranded car stands (an obstacle for every plan until an operator
    // clears it), so that a restart keeps them. Cars stranded before this version have
    // no known position (x, y, theta NULL).
    R"sql(
CREATE TABLE stranded_cars(
  plate TEXT PRIMARY KEY, x REAL, y REAL, theta REAL,
  length_m REAL NOT NULL, width_m REAL NOT NULL,
  leader TEXT NOT NULL DEFAULT '', follower TEXT NOT NULL DEFAULT '',
  job_id INTEGER, since_ms INTEGER NOT NULL);
INSERT INTO stranded_cars(plate, length_m, width_m, job_id, since_ms)
  SELECT plate, length_m, width_m, job_id, updated_ms FROM vehicles WHERE state = 'stranded';
)sql",
    // 6: where a parked car was set down, as its pair measured it (the midpoint of the
    // two robots' odometry when the lower completed): a retrieve docks on that pose, not
    // on the slot's centre. NULL: not measured (parked before this version).
    R"sql(
ALTER TABLE vehicles ADD COLUMN x REAL;
ALTER TABLE vehicles ADD COLUMN y REAL;
ALTER TABLE vehicles ADD COLUMN theta REAL;
)sql",
    // 7: the car's mass (declared with the park, or assumed from its size), which the
    // robots are told with their steps. 0: recorded before this version (the server then
    // assumes the mass from the car's size, layout::nominal_car_mass_kg).
    R"sql(
ALTER TABLE jobs ADD COLUMN car_mass_kg REAL NOT NULL DEFAULT 0;
ALTER TABLE vehicles ADD COLUMN mass_kg REAL NOT NULL DEFAULT 0;
ALTER TABLE stranded_cars ADD COLUMN mass_kg REAL NOT NULL DEFAULT 0;
)sql",
    // 8: token expiry, ms since the epoch; NULL: the token never expires (every token
    // issued before this version).
    R"sql(
ALTER TABLE api_tokens ADD COLUMN expires_ms INTEGER;
)sql",
};
constexpr int kMigrationCount = static_cast<int>(sizeof(kMigrations) / sizeof(kMigrations[0]));
static_assert(kMigrationCount == kSchemaVersion);

[[noreturn]] void fail(sqlite3* db, const std::string& what) {
  throw StoreError(what + ": " + (db ? sqlite3_errmsg(db) : "out of memory"));
}

/// A cached prepared statement; reset and unbound when the handle dies.
class Stmt {
 public:
  Stmt(sqlite3* db, sqlite3_stmt* s) : db_(db), s_(s) {}
  ~Stmt() {
    sqlite3_reset(s_);
    sqlite3_clear_bindings(s_);
  }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
  /// Ready to run again with new bindings.
  void reset() {
    sqlite3_reset(s_);
    sqlite3_clear_bindings(s_);
  }

  Stmt& bind(int i, std::int64_t v) { return check(sqlite3_bind_int64(s_, i, v)); }
  Stmt& bind(int i, int v) { return check(sqlite3_bind_int64(s_, i, v)); }
  Stmt& bind(int i, double v) { return check(sqlite3_bind_double(s_, i, v)); }
  Stmt& bind(int i, std::string_view v) {
    return check(sqlite3_bind_text(s_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT));
  }
  Stmt& bind(int i, const std::string& v) { return bind(i, std::string_view(v)); }
  Stmt& bind(int i, const char* v) { return bind(i, std::string_view(v)); }
  Stmt& bind_null(int i) { return check(sqlite3_bind_null(s_, i)); }
  Stmt& bind_opt(int i, const std::string& v) { return v.empty() ? bind_null(i) : bind(i, v); }

  /// true: a row is available; false: done.
  bool step() {
    const int rc = sqlite3_step(s_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    fail(db_, "sqlite step");
  }
  void run() {
    while (step()) {
    }
  }
  std::int64_t i64(int c) const { return sqlite3_column_int64(s_, c); }
  double f64(int c) const { return sqlite3_column_double(s_, c); }
  std::string str(int c) const {
    const auto* t = sqlite3_column_text(s_, c);
    return t ? std::string(reinterpret_cast<const char*>(t),
                           static_cast<std::size_t>(sqlite3_column_bytes(s_, c)))
             : std::string();
  }
  bool null(int c) const { return sqlite3_column_type(s_, c) == SQLITE_NULL; }

 private:
  Stmt& check(int rc) {
    if (rc != SQLITE_OK) fail(db_, "sqlite bind");
    return *this;
  }
  sqlite3* db_;
  sqlite3_stmt* s_;
};

struct Conn {
  sqlite3* db = nullptr;
  std::unordered_map<std::string, sqlite3_stmt*> cache;
  std::mutex mu;

  ~Conn() {
    for (auto& [k, s] : cache) sqlite3_finalize(s);
    if (db) sqlite3_close_v2(db);
  }
  void exec(const char* sql) {
    char* msg = nullptr;
    if (sqlite3_exec(db, sql, nullptr, nullptr, &msg) != SQLITE_OK) {
      std::string m = msg ? msg : "unknown";
      sqlite3_free(msg);
      throw StoreError(std::string("sqlite exec: ") + m);
    }
  }
  Stmt prepare(const std::string& sql) {
    auto it = cache.find(sql);
    if (it == cache.end()) {
      sqlite3_stmt* s = nullptr;
      if (sqlite3_prepare_v3(db, sql.c_str(), -1, SQLITE_PREPARE_PERSISTENT, &s, nullptr) !=
          SQLITE_OK) {
        fail(db, "sqlite prepare (" + sql + ")");
      }
      it = cache.emplace(sql, s).first;
    }
    return Stmt(db, it->second);
  }
  std::int64_t pragma_int(const std::string& pragma) {
    Stmt s = prepare(pragma);
    return s.step() ? s.i64(0) : 0;
  }
  int user_version() { return static_cast<int>(pragma_int("PRAGMA user_version")); }
};

void open_conn(Conn& c, const std::string& path, int busy_ms, bool create) {
  const int flags = SQLITE_OPEN_READWRITE | (create ? SQLITE_OPEN_CREATE : 0) |
                    SQLITE_OPEN_NOMUTEX;
  if (sqlite3_open_v2(path.c_str(), &c.db, flags, nullptr) != SQLITE_OK) {
    fail(c.db, "cannot open database '" + path + "'");
  }
  sqlite3_extended_result_codes(c.db, 1);
  sqlite3_busy_timeout(c.db, busy_ms);
  c.exec("PRAGMA foreign_keys=ON");
}

api::JobView read_job_row(const Stmt& s) {
  // Columns: id, kind, plate, state, reason, bay, slot, car_length_m,
  // car_width_m, created_ms, updated_ms, leader, follower, progress, car_mass_kg
  api::JobView j;
  j.id = s.i64(0);
  j.kind = api::job_kind_from(s.str(1)).value_or(api::JobKind::park);
  j.plate = s.str(2);
  j.state = api::job_state_from(s.str(3)).value_or(api::JobState::failed);
  j.reason = s.str(4);
  j.bay = s.str(5);
  j.slot = s.str(6);
  j.car.length_m = s.f64(7);
  j.car.width_m = s.f64(8);
  j.created_ms = s.i64(9);
  j.updated_ms = s.i64(10);
  j.leader = s.str(11);
  j.follower = s.str(12);
  j.progress = s.f64(13);
  j.car.mass_kg = s.f64(14);
  return j;
}
constexpr const char* kJobCols =
    "id, kind, plate, state, reason, bay, slot, car_length_m, car_width_m, created_ms, "
    "updated_ms, leader, follower, progress, car_mass_kg";

api::SlotState slot_state_from(const std::string& s) {
  if (s == "reserved") return api::SlotState::reserved;
  if (s == "occupied") return api::SlotState::occupied;
  return api::SlotState::free;
}
SlotRow read_slot_row(const Stmt& s) {
  SlotRow r;
  r.id = s.str(0);
  r.pose = {s.f64(1), s.f64(2), s.f64(3)};
  r.length_m = s.f64(4);
  r.width_m = s.f64(5);
  r.state = slot_state_from(s.str(6));
  r.plate = s.str(7);
  r.job_id = s.i64(8);
  return r;
}
constexpr const char* kSlotCols = "id, x, y, theta, length_m, width_m, state, plate, job_id";

api::VehicleView read_vehicle_row(const Stmt& s) {
  api::VehicleView v;
  v.plate = s.str(0);
  v.state = api::vehicle_state_from(s.str(1)).value_or(api::VehicleState::stranded);
  v.slot = s.str(2);
  v.car = {s.f64(3), s.f64(4), s.f64(10)};
  v.job_id = s.i64(5);
  v.updated_ms = s.i64(6);
  if (!s.null(7) && !s.null(8) && !s.null(9)) v.position = api::Pose2{s.f64(7), s.f64(8), s.f64(9)};
  return v;
}
constexpr const char* kVehicleCols =
    "plate, state, slot, length_m, width_m, job_id, updated_ms, x, y, theta, mass_kg";

std::string cat(const char* a, const char* b, const char* c = "") {
  return std::string(a) + b + c;
}

}  // namespace

std::int64_t now_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

/// A mutex that hands itself over in the order it was asked for. The write
/// connection is shared by the committer (job submissions), the engine
/// (state changes, robot poses) and the telemetry writer, and each write
/// waits for its fsync. With a plain std::mutex a thread that writes again
/// at once (the telemetry writer draining its queue during transports) could
/// take the lock back before a woken waiter ran, again and again on a loaded
/// machine: submissions waited behind it for more than 30 s (the e2e
/// bad-jobs test under load 15-40). In turn, a write waits at most for those
/// asked for before it.
class FairMutex {
 public:
  void lock() {
    std::unique_lock lk(m_);
    const std::uint64_t mine = next_++;
    cv_.wait(lk, [&] { return serving_ == mine; });
  }
  void unlock() {
    {
      std::lock_guard lk(m_);
      ++serving_;
    }
    cv_.notify_all();
  }

 private:
  std::mutex m_;
  std::condition_variable cv_;
  std::uint64_t next_ = 0, serving_ = 0;
};

/// How long a TRUNCATE checkpoint waits for readers still on the WAL to end
/// (busy handler of the checkpointer's connection) while it holds the write
/// turn. This store's reads are single statements of milliseconds; a reader
/// that keeps its snapshot longer (another process) makes the checkpoint stop
/// there, as PASSIVE, rather than hold every writer up for the busy timeout.
constexpr int kTruncateBusyMs = 200;
/// Bytes per WAL frame beyond the page: its header.
constexpr std::int64_t kWalFrameHeaderBytes = 24;

struct Store::Impl {
  Conn writer;
  FairMutex write_turn;  ///< taken by every write transaction (Store::write), in order
  Conn reader;
  int version = 0;
  // Background checkpointer.
  Conn checkpointer;
  std::thread ckpt_thread;
  std::mutex ckpt_mu;
  std::condition_variable ckpt_cv;
  bool ckpt_stop = false;
  bool turn_handed = false;  ///< the write turn is the checkpointer's (under ckpt_mu)
  // The WAL's length in pages, as the writer's last commit left it, and the
  // length at which the next write turn goes to the checkpointer. Both are
  // only touched by the holder of the write turn.
  int wal_pages = 0;
  int wal_limit_pages = 0;
  int truncate_at_pages = 0;

  ~Impl() {
    {
      std::lock_guard lk(ckpt_mu);
      ckpt_stop = true;
    }
    ckpt_cv.notify_all();
    if (ckpt_thread.joinable()) ckpt_thread.join();
  }

  /// Called with the write turn held, after a commit: true if the turn went
  /// to the checkpointer, which gives it back once the WAL is emptied.
  bool hand_turn_if_wal_full() {
    if (!ckpt_thread.joinable() || wal_pages < truncate_at_pages) return false;
    {
      std::lock_guard lk(ckpt_mu);
      turn_handed = true;
    }
    ckpt_cv.notify_all();
    return true;
  }

  /// With the write turn held: no write can come between, so the WAL is
  /// copied whole and starts over empty.
  void truncate_wal() {
    const int rc = sqlite3_wal_checkpoint_v2(checkpointer.db, nullptr, SQLITE_CHECKPOINT_TRUNCATE, nullptr, nullptr);
    if (rc == SQLITE_OK) {
      wal_pages = 0;
      truncate_at_pages = wal_limit_pages;
    } else {  // a reader kept an old snapshot: again after as many pages more
      truncate_at_pages = wal_pages + wal_limit_pages;
    }
  }

  void checkpointer_loop(std::chrono::milliseconds period) {
    std::unique_lock lk(ckpt_mu);
    for (;;) {
      ckpt_cv.wait_for(lk, period, [this] { return ckpt_stop || turn_handed; });
      if (turn_handed) {
        lk.unlock();
        truncate_wal();
        lk.lock();
        turn_handed = false;
        write_turn.unlock();
        continue;
      }
      if (ckpt_stop) return;
      lk.unlock();
      // PASSIVE: copies what it can without blocking writers or readers.
      sqlite3_wal_checkpoint_v2(checkpointer.db, nullptr, SQLITE_CHECKPOINT_PASSIVE, nullptr, nullptr);
      lk.lock();
    }
  }

  /// The background checkpointer; SQLite's automatic one is off.
  void start_checkpointer(const std::string& path, const Options& o) {
    writer.exec("PRAGMA wal_autocheckpoint=0");
    const std::int64_t page = writer.pragma_int("PRAGMA page_size");
    wal_limit_pages = static_cast<int>(std::max<std::int64_t>(1, o.wal_limit_bytes / (page + kWalFrameHeaderBytes)));
    truncate_at_pages = wal_limit_pages;
    writer.exec(("PRAGMA journal_size_limit=" + std::to_string(o.wal_limit_bytes)).c_str());
    sqlite3_wal_hook(
        writer.db,
        [](void* self, sqlite3*, const char*, int pages) {
          static_cast<Impl*>(self)->wal_pages = pages;
          return SQLITE_OK;
        },
        this);
    open_conn(checkpointer, path, kTruncateBusyMs, false);
    // A connection opens the WAL only when it first reads: until then a
    // checkpoint through it does nothing at all.
    checkpointer.exec("SELECT 1 FROM sqlite_schema LIMIT 1");
    ckpt_thread = std::thread([this, period = std::chrono::milliseconds(o.checkpoint_interval_ms)] {
      checkpointer_loop(period);
    });
  }
};

Store::Store(const std::string& path) : Store(path, Options{}) {}

Store::Store(const std::string& path, Options o) : impl_(std::make_unique<Impl>()) {
  if (o.target_version < 1 || o.target_version > kSchemaVersion) {
    throw StoreError("target schema version out of range");
  }
  Conn& w = impl_->writer;
  open_conn(w, path, o.busy_timeout_ms, true);
  w.exec("PRAGMA journal_mode=WAL");
  w.exec("PRAGMA synchronous=FULL");
  int v = w.user_version();
  if (v > kSchemaVersion) {
    throw StoreError("database schema version " + std::to_string(v) +
                     " is newer than this server (" + std::to_string(kSchemaVersion) + ")");
  }
  for (; v < o.target_version; ++v) {
    w.exec("BEGIN IMMEDIATE");
    try {
      w.exec(kMigrations[v]);
      w.exec(("PRAGMA user_version=" + std::to_string(v + 1)).c_str());
      w.exec("COMMIT");
    } catch (...) {
      sqlite3_exec(w.db, "ROLLBACK", nullptr, nullptr, nullptr);
      throw;
    }
  }
  impl_->version = w.user_version();
  open_conn(impl_->reader, path, o.busy_timeout_ms, false);
  if (o.checkpoint_interval_ms > 0) impl_->start_checkpointer(path, o);
}

Store::~Store() = default;

int Store::schema_version() const { return impl_->version; }

namespace {
/// Holds the write turn; gives it back at the end unless it was handed on.
struct WriteTurn {
  FairMutex& turn;
  bool handed_on = false;
  explicit WriteTurn(FairMutex& t) : turn(t) { turn.lock(); }
  ~WriteTurn() {
    if (!handed_on) turn.unlock();
  }
  WriteTurn(const WriteTurn&) = delete;
  WriteTurn& operator=(const WriteTurn&) = delete;
};
}  // namespace

void Store::write(const std::function<void(Tx&)>& fn) {
  Conn& w = impl_->writer;
  WriteTurn turn(impl_->write_turn);
  w.exec("BEGIN IMMEDIATE");
  try {
    Tx tx(&w);
    fn(tx);
    w.exec("COMMIT");
  } catch (...) {
    sqlite3_exec(w.db, "ROLLBACK", nullptr, nullptr, nullptr);
    throw;
  }
  // Committed: from here nothing may throw (the caller would take the write for failed).
  turn.handed_on = impl_->hand_turn_if_wal_full();
}

void Store::sync_garage(const std::string& name, const std::vector<SlotRow>& slots,
                        const std::vector<BayRow>& bays) {
  Conn& w = impl_->writer;
  write([&](Tx&) {
    w.prepare("INSERT INTO garage(id, name) VALUES(1, ?) ON CONFLICT(id) DO UPDATE SET name=excluded.name")
        .bind(1, name)
        .run();
    for (const auto& s : slots) {
      w.prepare(
           "INSERT INTO slots(id, x, y, theta, length_m, width_m) VALUES(?,?,?,?,?,?) "
           "ON CONFLICT(id) DO UPDATE SET x=excluded.x, y=excluded.y, theta=excluded.theta, "
           "length_m=excluded.length_m, width_m=excluded.width_m")
          .bind(1, s.id).bind(2, s.pose.x).bind(3, s.pose.y).bind(4, s.pose.theta)
          .bind(5, s.length_m).bind(6, s.width_m)
          .run();
    }
    for (const auto& b : bays) {
      w.prepare(
           "INSERT INTO bays(id, kind, x, y, theta) VALUES(?,?,?,?,?) ON CONFLICT(id) DO UPDATE "
           "SET kind=excluded.kind, x=excluded.x, y=excluded.y, theta=excluded.theta")
          .bind(1, b.id).bind(2, b.kind).bind(3, b.pose.x).bind(4, b.pose.y).bind(5, b.pose.theta)
          .run();
    }
  });
}

// ---------------------------------------------------------------- Tx

namespace {
Conn& C(void* p) { return *static_cast<Conn*>(p); }
}  // namespace

std::optional<api::VehicleView> Tx::vehicle(const std::string& plate) {
  Stmt s = C(conn_).prepare(cat("SELECT ", kVehicleCols, " FROM vehicles WHERE plate=?"));
  s.bind(1, plate);
  if (!s.step()) return std::nullopt;
  return read_vehicle_row(s);
}

std::optional<SlotRow> Tx::slot(const std::string& id) {
  Stmt s = C(conn_).prepare(cat("SELECT ", kSlotCols, " FROM slots WHERE id=?"));
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  return read_slot_row(s);
}

std::optional<api::JobView> Tx::job(std::int64_t id) {
  Stmt s = C(conn_).prepare(cat("SELECT ", kJobCols, " FROM jobs WHERE id=?"));
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  return read_job_row(s);
}

std::int64_t Tx::active_job_for_slot(const std::string& slot) {
  Stmt s = C(conn_).prepare(
      "SELECT id FROM jobs WHERE slot=? AND state NOT IN ('done','failed','cancelled') LIMIT 1");
  s.bind(1, slot);
  return s.step() ? s.i64(0) : 0;
}

std::int64_t Tx::active_job_for_plate(const std::string& plate) {
  Stmt s = C(conn_).prepare(
      "SELECT id FROM jobs WHERE plate=? AND state NOT IN ('done','failed','cancelled') LIMIT 1");
  s.bind(1, plate);
  return s.step() ? s.i64(0) : 0;
}

std::int64_t Tx::insert_job(const api::JobView& j) {
  Conn& c = C(conn_);
  const std::int64_t t = now_ms();
  {
    Stmt s = c.prepare(
        "INSERT INTO jobs(kind, plate, state, reason, bay, slot, car_length_m, car_width_m, "
        "created_ms, updated_ms, car_mass_kg) VALUES(?,?,'queued','',?,?,?,?,?,?,?)");
    s.bind(1, api::to_string(j.kind)).bind(2, j.plate).bind(3, j.bay).bind_opt(4, j.slot)
        .bind(5, j.car.length_m).bind(6, j.car.width_m).bind(7, t).bind(8, t).bind(9, j.car.mass_kg);
    s.run();
  }
  const std::int64_t id = sqlite3_last_insert_rowid(c.db);
  Stmt e = c.prepare(
      "INSERT INTO job_events(job_id, from_state, to_state, reason, at_ms) VALUES(?,NULL,'queued',?,?)");
  e.bind(1, id).bind(2, j.reason).bind(3, t).run();
  return id;
}

void Tx::set_job_state(std::int64_t id, api::JobState from, api::JobState to,
                       const std::string& reason) {
  if (!api::is_valid_transition(from, to)) {
    throw StoreError("invalid job transition " + std::string(api::to_string(from)) + " -> " +
                     std::string(api::to_string(to)));
  }
  Conn& c = C(conn_);
  const std::int64_t t = now_ms();
  {
    Stmt s = c.prepare("UPDATE jobs SET state=?, reason=?, updated_ms=? WHERE id=? AND state=?");
    s.bind(1, api::to_string(to)).bind(2, reason).bind(3, t).bind(4, id).bind(5, api::to_string(from));
    s.run();
  }
  if (sqlite3_changes(c.db) != 1) {
    throw StoreError("job " + std::to_string(id) + " is not in state " +
                     std::string(api::to_string(from)));
  }
  Stmt e = c.prepare(
      "INSERT INTO job_events(job_id, from_state, to_state, reason, at_ms) VALUES(?,?,?,?,?)");
  e.bind(1, id).bind(2, api::to_string(from)).bind(3, api::to_string(to)).bind(4, reason).bind(5, t);
  e.run();
}

void Tx::set_job_assignment(std::int64_t id, const std::string& slot, const std::string& leader,
                            const std::string& follower) {
  Stmt s = C(conn_).prepare("UPDATE jobs SET slot=?, leader=?, follower=?, updated_ms=? WHERE id=?");
  s.bind_opt(1, slot).bind(2, leader).bind(3, follower).bind(4, now_ms()).bind(5, id).run();
}

void Tx::set_job_progress(std::int64_t id, double progress) {
  Stmt s = C(conn_).prepare("UPDATE jobs SET progress=?, updated_ms=? WHERE id=?");
  s.bind(1, progress).bind(2, now_ms()).bind(3, id).run();
}

void Tx::put_vehicle(const api::VehicleView& v) {
  Stmt s = C(conn_).prepare(
      "INSERT INTO vehicles(plate, state, slot, length_m, width_m, job_id, updated_ms, x, y, theta, mass_kg) "
      "VALUES(?,?,?,?,?,?,?,?,?,?,?) ON CONFLICT(plate) DO UPDATE SET state=excluded.state, "
      "slot=excluded.slot, length_m=excluded.length_m, width_m=excluded.width_m, "
      "job_id=excluded.job_id, updated_ms=excluded.updated_ms, x=excluded.x, y=excluded.y, "
      "theta=excluded.theta, mass_kg=excluded.mass_kg");
  s.bind(1, v.plate).bind(2, api::to_string(v.state)).bind_opt(3, v.slot).bind(4, v.car.length_m)
      .bind(5, v.car.width_m).bind(6, v.job_id).bind(7, now_ms());
  if (v.position) s.bind(8, v.position->x).bind(9, v.position->y).bind(10, v.position->theta);
  else s.bind_null(8).bind_null(9).bind_null(10);
  s.bind(11, v.car.mass_kg);
  s.run();
}

namespace {
constexpr const char* kStrandedColumns =
    "SELECT plate, x, y, theta, length_m, width_m, leader, follower, job_id, since_ms, mass_kg FROM stranded_cars";
/// A row of kStrandedColumns.
StrandedRow stranded_row(const Stmt& s) {
  StrandedRow c;
  c.plate = s.str(0);
  if (!s.null(1) && !s.null(2) && !s.null(3)) c.pose = api::Pose2{s.f64(1), s.f64(2), s.f64(3)};
  c.car = api::CarDims{s.f64(4), s.f64(5), s.f64(10)};
  c.leader = s.str(6);
  c.follower = s.str(7);
  c.job_id = s.null(8) ? 0 : s.i64(8);
  c.since_ms = s.i64(9);
  return c;
}
}  // namespace

void Tx::put_stranded(const StrandedRow& c) {
  Stmt s = C(conn_).prepare(
      "INSERT INTO stranded_cars(plate, x, y, theta, length_m, width_m, leader, follower, job_id, since_ms, "
      "mass_kg) VALUES(?,?,?,?,?,?,?,?,?,?,?) ON CONFLICT(plate) DO UPDATE SET x=excluded.x, y=excluded.y, "
      "theta=excluded.theta, length_m=excluded.length_m, width_m=excluded.width_m, leader=excluded.leader, "
      "follower=excluded.follower, job_id=excluded.job_id, mass_kg=excluded.mass_kg");
  s.bind(1, c.plate);
  if (c.pose) s.bind(2, c.pose->x).bind(3, c.pose->y).bind(4, c.pose->theta);
  else s.bind_null(2).bind_null(3).bind_null(4);
  s.bind(5, c.car.length_m).bind(6, c.car.width_m).bind(7, c.leader).bind(8, c.follower);
  if (c.job_id) s.bind(9, c.job_id);
  else s.bind_null(9);
  s.bind(10, c.since_ms ? c.since_ms : now_ms());
  s.bind(11, c.car.mass_kg);
  s.run();
}

std::optional<StrandedRow> Tx::stranded(const std::string& plate) {
  Stmt s = C(conn_).prepare(std::string(kStrandedColumns) + " WHERE plate=?");
  s.bind(1, plate);
  if (!s.step()) return std::nullopt;
  return stranded_row(s);
}

bool Tx::delete_stranded(const std::string& plate) {
  Conn& c = C(conn_);
  c.prepare("DELETE FROM stranded_cars WHERE plate=?").bind(1, plate).run();
  return sqlite3_changes(c.db) > 0;
}

void Tx::delete_vehicle(const std::string& plate) {
  C(conn_).prepare("DELETE FROM vehicles WHERE plate=?").bind(1, plate).run();
}
void Tx::savepoint() { C(conn_).prepare("SAVEPOINT item").run(); }
void Tx::release_savepoint() { C(conn_).prepare("RELEASE item").run(); }
void Tx::rollback_savepoint() {
  C(conn_).prepare("ROLLBACK TO item").run();
  C(conn_).prepare("RELEASE item").run();
}

void Tx::set_slot(const std::string& id, api::SlotState state, const std::string& plate,
                  std::int64_t job_id) {
  Conn& c = C(conn_);
  Stmt s = c.prepare("UPDATE slots SET state=?, plate=?, job_id=? WHERE id=?");
  s.bind(1, api::to_string(state)).bind_opt(2, plate);
  if (job_id) s.bind(3, job_id);
  else s.bind_null(3);
  s.bind(4, id).run();
  if (sqlite3_changes(c.db) != 1) throw StoreError("unknown slot " + id);
}

void Tx::put_robot_secret(const std::string& id, const std::string& secret) {
  Stmt s = C(conn_).prepare(
      "INSERT INTO robots(id, secret) VALUES(?,?) ON CONFLICT(id) DO UPDATE SET secret=excluded.secret");
  s.bind(1, id).bind(2, secret).run();
}

std::int64_t Tx::add_token(const std::string& token_hash, const std::string& role,
                          const std::string& label, std::optional<std::int64_t> lifetime_ms) {
  if (role != "viewer" && role != "operator" && role != "admin") {
    throw StoreError("unknown role '" + role + "' (viewer, operator or admin)");
  }
  if (lifetime_ms && *lifetime_ms <= 0) throw StoreError("a token's lifetime must be positive");
  Conn& c = C(conn_);
  Stmt s = c.prepare(
      "INSERT INTO api_tokens(token_hash, role, label, created_ms, expires_ms) VALUES(?,?,?,?,?)");
  const std::int64_t created = now_ms();
  s.bind(1, token_hash).bind(2, role).bind(3, label).bind(4, created);
  if (lifetime_ms) s.bind(5, created + *lifetime_ms);
  else s.bind_null(5);
  s.run();
  return sqlite3_last_insert_rowid(c.db);
}

bool Tx::delete_token(std::int64_t id) {
  Conn& c = C(conn_);
  c.prepare("DELETE FROM api_tokens WHERE id=?").bind(1, id).run();
  return sqlite3_changes(c.db) > 0;
}

// ---------------------------------------------------------------- reads

std::optional<api::JobView> Store::job(std::int64_t id) {
  Conn& r = impl_->reader;
  std::lock_guard lk(r.mu);
  Stmt s = r.prepare(cat("SELECT ", kJobCols, " FROM jobs WHERE id=?"));
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  return read_job_row(s);
}

std::vector<api::JobEventView> Store::job_events(std::int64_t id) {
  Conn& r = impl_->reader;
  std::lock_guard lk(r.mu);
  Stmt s = r.prepare(
      "SELECT id, from_state, to_state, reason, at_ms FROM job_events WHERE job_id=? ORDER BY id");
  s.bind(1, id);
  std::vector<api::JobEventView> out;
  while (s.step()) {
    api::JobEventView e;
    e.job_id = id;
    e.seq = s.i64(0);
    if (!s.null(1)) e.from = api::job_state_from(s.str(1));
    e.to = api::job_state_from(s.str(2)).value_or(api::JobState::failed);
    e.reason = s.str(3);
    e.at_ms = s.i64(4);
    out.push_back(std::move(e));
  }
  return out;
}

std::vector<api::JobView> Store::jobs(const JobFilter& f) {
  Conn& r = impl_->reader;
  std::lock_guard lk(r.mu);
  std::string sql = cat("SELECT ", kJobCols, " FROM jobs WHERE id > ?1");
  if (f.state) sql += " AND state = ?2";
  if (f.plate) sql += " AND plate = ?3";
  sql += " ORDER BY id LIMIT ?4";
  Stmt s = r.prepare(sql);
  s.bind(1, f.after_id);
  if (f.state) s.bind(2, api::to_string(*f.state));
  if (f.plate) s.bind(3, *f.plate);
  s.bind(4, f.limit);
  std::vector<api::JobView> out;
  while (s.step()) out.push_back(read_job_row(s));
  return out;
}

std::vector<api::JobView> Store::unfinished_jobs() {
  Conn& r = impl_->reader;
  std::lock_guard lk(r.mu);
  Stmt s = r.prepare(cat("SELECT ", kJobCols,
                         " FROM jobs WHERE state NOT IN ('done','failed','cancelled') ORDER BY id"));
  std::vector<api::JobView> out;
  while (s.step()) out.push_back(read_job_row(s));
  return out;
}

std::vector<SlotRow> Store::slots() {
  Conn& r = impl_->reader;
  std::lock_guard lk(r.mu);
  Stmt s = r.prepare(cat("SELECT ", kSlotCols, " FROM slots ORDER BY id"));
  std::vector<SlotRow> out;
  while (s.step()) out.push_back(read_slot_row(s));
  return out;
}

std::vector<BayRow> Store::bays() {
  Conn& r = impl_->reader;
  std::lock_guard lk(r.mu);
  Stmt s = r.prepare("SELECT id, kind, x, y, theta FROM bays ORDER BY id");
  std::vector<BayRow> out;
  while (s.step()) out.push_back(BayRow{s.str(0), s.str(1), {s.f64(2), s.f64(3), s.f64(4)}});
  return out;
}

std::optional<api::VehicleView> Store::vehicle(const std::string& plate) {
  Conn& r = impl_->reader;
  std::lock_guard lk(r.mu);
  Stmt s = r.prepare(cat("SELECT ", kVehicleCols, " FROM vehicles WHERE plate=?"));
  s.bind(1, plate);
  if (!s.step()) return std::nullopt;
  return read_vehicle_row(s);
}

std::vector<std::optional<api::VehicleView>> Store::vehicles(const std::vector<std::string>& plates) {
  std::vector<std::optional<api::VehicleView>> out;
  out.reserve(plates.size());
  Conn& r = impl_->reader;
  std::lock_guard lk(r.mu);
  Stmt s = r.prepare(cat("SELECT ", kVehicleCols, " FROM vehicles WHERE plate=?"));
  for (const auto& p : plates) {
    s.reset();
    s.bind(1, p);
    out.push_back(s.step() ? std::optional(read_vehicle_row(s)) : std::nullopt);
  }
  return out;
}

namespace {
constexpr const char* kTokenCols = "SELECT id, role, label, created_ms, expires_ms FROM api_tokens";
TokenRow read_token_row(const Stmt& s) {
  TokenRow t{s.i64(0), s.str(1), s.str(2), s.i64(3), std::nullopt};
  if (!s.null(4)) t.expires_ms = s.i64(4);
  return t;
}
}  // namespace

std::optional<TokenRow> Store::find_token(const std::string& token_hash) {
  Conn& r = impl_->reader;
  std::lock_guard lk(r.mu);
  Stmt s = r.prepare(cat(kTokenCols, " WHERE token_hash=?"));
  s.bind(1, token_hash);
  if (!s.step()) return std::nullopt;
  return read_token_row(s);
}

std::optional<TokenRow> Store::token(std::int64_t id) {
  Conn& r = impl_->reader;
  std::lock_guard lk(r.mu);
  Stmt s = r.prepare(cat(kTokenCols, " WHERE id=?"));
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  return read_token_row(s);
}

std::vector<TokenRow> Store::tokens() {
  Conn& r = impl_->reader;
  std::lock_guard lk(r.mu);
  Stmt s = r.prepare(cat(kTokenCols, " ORDER BY id"));
  std::vector<TokenRow> out;
  while (s.step()) out.push_back(read_token_row(s));
  return out;
}

std::optional<std::string> Store::robot_secret(const std::string& id) {
  Conn& r = impl_->reader;
  std::lock_guard lk(r.mu);
  Stmt s = r.prepare("SELECT secret FROM robots WHERE id=? AND secret IS NOT NULL");
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  return s.str(0);
}

std::vector<StrandedRow> Store::stranded_cars() {
  Conn& r = impl_->reader;
  std::lock_guard lk(r.mu);
  Stmt s = r.prepare(std::string(kStrandedColumns) + " ORDER BY since_ms, plate");
  std::vector<StrandedRow> out;
  while (s.step()) out.push_back(stranded_row(s));
  return out;
}

std::vector<RobotRow> Store::robots() {
  Conn& r = impl_->reader;
  std::lock_guard lk(r.mu);
  Stmt s = r.prepare(
      "SELECT id, x, y, theta, last_seen_ms, secret IS NOT NULL FROM robots ORDER BY id");
  std::vector<RobotRow> out;
  while (s.step()) {
    out.push_back(RobotRow{s.str(0), {s.f64(1), s.f64(2), s.f64(3)}, s.i64(4), s.i64(5) != 0});
  }
  return out;
}

std::vector<std::pair<api::JobState, std::int64_t>> Store::job_counts() {
  std::vector<std::pair<api::JobState, std::int64_t>> out;
  for (int i = 0; i <= static_cast<int>(api::JobState::cancelled); ++i) {
    out.emplace_back(static_cast<api::JobState>(i), 0);
  }
  Conn& r = impl_->reader;
  std::lock_guard lk(r.mu);
  Stmt s = r.prepare("SELECT state, COUNT(*) FROM jobs GROUP BY state");
  while (s.step()) {
    if (auto st = api::job_state_from(s.str(0))) out[static_cast<std::size_t>(*st)].second = s.i64(1);
  }
  return out;
}

void Store::note_robot_pose(const std::string& id, const api::Pose2& pose) {
  Conn& w = impl_->writer;
  write([&](Tx&) {
    w.prepare(
         "INSERT INTO robots(id, x, y, theta, last_seen_ms) VALUES(?,?,?,?,?) ON CONFLICT(id) DO "
         "UPDATE SET x=excluded.x, y=excluded.y, theta=excluded.theta, last_seen_ms=excluded.last_seen_ms")
        .bind(1, id).bind(2, pose.x).bind(3, pose.y).bind(4, pose.theta).bind(5, now_ms())
        .run();
  });
}

std::size_t Store::add_telemetry(std::int64_t job_id, const std::string& robot, const std::string& role,
                                 const std::vector<TelemetryRow>& samples, std::size_t max_rows) {
  if (role != "leader" && role != "follower") throw StoreError("telemetry role must be leader or follower");
  if (samples.empty()) return 0;
  Conn& w = impl_->writer;
  std::size_t added = 0;
  write([&](Tx&) {
    Stmt c = w.prepare("SELECT COUNT(*) FROM job_telemetry WHERE job_id=? AND robot=?");
    c.bind(1, job_id).bind(2, robot);
    const auto have = c.step() ? static_cast<std::size_t>(c.i64(0)) : 0;
    if (have >= max_rows) return;
    const std::size_t room = max_rows - have;
    for (const auto& t : samples) {
      if (added >= room) break;
      Stmt s = w.prepare(
          "INSERT OR IGNORE INTO job_telemetry(job_id, robot, role, clock_s, fx, fy, mz, x, y, theta) "
          "VALUES(?,?,?,?,?,?,?,?,?,?)");
      s.bind(1, job_id).bind(2, robot).bind(3, role).bind(4, t.clock_s).bind(5, t.fx).bind(6, t.fy)
          .bind(7, t.mz).bind(8, t.x).bind(9, t.y).bind(10, t.theta);
      s.run();
      added += static_cast<std::size_t>(sqlite3_changes(w.db));
    }
  });
  return added;
}

std::vector<TelemetryRow> Store::telemetry(std::int64_t job_id) {
  Conn& r = impl_->reader;
  std::lock_guard lk(r.mu);
  Stmt s = r.prepare(
      "SELECT robot, role, clock_s, fx, fy, mz, x, y, theta FROM job_telemetry WHERE job_id=? "
      "ORDER BY robot, clock_s");
  s.bind(1, job_id);
  std::vector<TelemetryRow> out;
  while (s.step()) {
    TelemetryRow t;
    t.robot = s.str(0);
    t.role = s.str(1);
    t.clock_s = s.f64(2);
    t.fx = s.f64(3);
    t.fy = s.f64(4);
    t.mz = s.f64(5);
    t.x = s.f64(6);
    t.y = s.f64(7);
    t.theta = s.f64(8);
    out.push_back(std::move(t));
  }
  return out;
}

}  // namespace icart::db
