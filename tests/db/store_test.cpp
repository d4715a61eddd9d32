#include "icart/db/store.hpp"

#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <string>
#include <thread>

namespace fs = std::filesystem;
using namespace icart;

namespace {
struct TempDb {
  fs::path dir;
  TempDb() {
    char tmpl[] = "/tmp/icart-db-XXXXXX";
    dir = mkdtemp(tmpl);
  }
  ~TempDb() { fs::remove_all(dir); }
  std::string path() const { return (dir / "garage.db").string(); }
};

void seed_garage(db::Store& s) {
  s.sync_garage("test",
                {{"S1", {10, 2, 0}, 5.5, 2.5, api::SlotState::free, "", 0},
                 {"S2", {10, 6, 0}, 4.5, 2.2, api::SlotState::free, "", 0}},
                {{"E1", "entry", {0, 0, 0}}, {"X1", "exit", {0, 5, 0}}});
}

/// A DB at schema `version`, as an old server left it, with `seed` (SQL of
/// that version's shape) written directly.
void old_db(const TempDb& t, int version, const char* seed) {
  {
    db::Store old(t.path(), db::Store::Options{version, 5000});
    ASSERT_EQ(old.schema_version(), version);
  }
  sqlite3* d = nullptr;
  ASSERT_EQ(sqlite3_open(t.path().c_str(), &d), SQLITE_OK);
  const int rc = sqlite3_exec(d, seed, nullptr, nullptr, nullptr);
  sqlite3_close(d);
  ASSERT_EQ(rc, SQLITE_OK);
}

api::JobView park(const std::string& plate) {
  api::JobView j;
  j.kind = api::JobKind::park;
  j.plate = plate;
  j.bay = "E1";
  j.car = {4.4, 1.8};
  return j;
}

int64_t count(const std::string& path, const char* sql) {
  sqlite3* d = nullptr;
  sqlite3_open(path.c_str(), &d);
  sqlite3_stmt* s = nullptr;
  sqlite3_prepare_v2(d, sql, -1, &s, nullptr);
  int64_t n = -1;
  if (sqlite3_step(s) == SQLITE_ROW) n = sqlite3_column_int64(s, 0);
  sqlite3_finalize(s);
  sqlite3_close(d);
  return n;
}
}  // namespace

TEST(Store, CreatesLatestSchemaWithWalAndForeignKeys) {
  TempDb t;
  db::Store s(t.path());
  EXPECT_EQ(s.schema_version(), db::kSchemaVersion);
  EXPECT_EQ(count(t.path(), "PRAGMA user_version"), db::kSchemaVersion);
  sqlite3* d = nullptr;
  sqlite3_open(t.path().c_str(), &d);
  sqlite3_stmt* st = nullptr;
  sqlite3_prepare_v2(d, "PRAGMA journal_mode", -1, &st, nullptr);
  ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
  EXPECT_STREQ(reinterpret_cast<const char*>(sqlite3_column_text(st, 0)), "wal");
  sqlite3_finalize(st);
  sqlite3_close(d);
}

TEST(Store, ForeignKeysRejectJobForUnknownBay) {
  TempDb t;
  db::Store s(t.path());
  seed_garage(s);
  auto j = park("AB-1");
  j.bay = "NOPE";
  EXPECT_THROW(s.write([&](db::Tx& tx) { tx.insert_job(j); }), db::StoreError);
  EXPECT_EQ(count(t.path(), "SELECT COUNT(*) FROM jobs"), 0);
}

TEST(Store, MigratesFromVersionOneKeepingData) {
  TempDb t;
  // Write v1-shaped rows directly, as an old server would have.
  const char* seed = R"sql(
    INSERT INTO garage(id,name) VALUES(1,'old');
    INSERT INTO bays(id,kind,x,y,theta) VALUES('E1','entry',0,0,0);
    INSERT INTO slots(id,x,y,theta,length_m,width_m) VALUES('S1',1,2,0,5,2.4);
    INSERT INTO jobs(kind,plate,state,bay,slot,car_length_m,car_width_m,created_ms,updated_ms)
      VALUES('park','OLD-1','queued','E1','S1',4.2,1.7,1,1);
    INSERT INTO job_events(job_id,from_state,to_state,at_ms) VALUES(1,NULL,'queued',1);
    INSERT INTO api_tokens(token_hash,role,created_ms) VALUES('abc','admin',1);
  )sql";
  ASSERT_NO_FATAL_FAILURE(old_db(t, 1, seed));

  db::Store s(t.path());
  EXPECT_EQ(s.schema_version(), db::kSchemaVersion);
  auto j = s.job(1);
  ASSERT_TRUE(j);
  EXPECT_EQ(j->plate, "OLD-1");
  EXPECT_EQ(j->state, api::JobState::queued);
  EXPECT_EQ(j->leader, "");  // column added by migration 2 with its default
  EXPECT_EQ(j->progress, 0);
  auto tok = s.find_token("abc");
  ASSERT_TRUE(tok);
  EXPECT_EQ(tok->role, "admin");
  EXPECT_EQ(tok->label, "");  // added by migration 3
  EXPECT_EQ(s.job_events(1).size(), 1u);
}

// Version 5 keeps where stranded cars stand. A version-4 DB's stranded cars
// are carried over (their position was never stored: unknown), the rest
// untouched.
TEST(Store, MigratesFromVersionFourKeepingStrandedCars) {
  TempDb t;
  const char* seed = R"sql(
    INSERT INTO garage(id,name) VALUES(1,'old');
    INSERT INTO bays(id,kind,x,y,theta) VALUES('E1','entry',0,0,0);
    INSERT INTO slots(id,x,y,theta,length_m,width_m,state,plate) VALUES('S1',1,2,0,5,2.4,'occupied','PARKED-1');
    INSERT INTO jobs(kind,plate,state,bay,slot,car_length_m,car_width_m,created_ms,updated_ms)
      VALUES('park','STUCK-1','failed','E1','S1',4.2,1.7,1,7);
    INSERT INTO vehicles(plate,state,slot,length_m,width_m,job_id,updated_ms) VALUES('STUCK-1','stranded',NULL,4.2,1.7,1,7);
    INSERT INTO vehicles(plate,state,slot,length_m,width_m,job_id,updated_ms) VALUES('PARKED-1','parked','S1',4.5,1.8,NULL,3);
  )sql";
  ASSERT_NO_FATAL_FAILURE(old_db(t, 4, seed));

  db::Store s(t.path());
  EXPECT_EQ(s.schema_version(), db::kSchemaVersion);
  const auto cars = s.stranded_cars();
  ASSERT_EQ(cars.size(), 1u);
  EXPECT_EQ(cars[0].plate, "STUCK-1");
  EXPECT_FALSE(cars[0].pose);  // not known before version 5
  EXPECT_DOUBLE_EQ(cars[0].car.length_m, 4.2);
  EXPECT_DOUBLE_EQ(cars[0].car.width_m, 1.7);
  EXPECT_EQ(cars[0].job_id, 1);
  EXPECT_EQ(cars[0].since_ms, 7);
  EXPECT_EQ(s.vehicle("STUCK-1")->state, api::VehicleState::stranded);
  EXPECT_EQ(s.vehicle("PARKED-1")->state, api::VehicleState::parked);
}

// Version 6 records where a parked car was set down; cars parked before it
// have none (a retrieve then docks on the slot's centre).
TEST(Store, MigratesFromVersionFiveAndKeepsAParkedCarsMeasuredPosition) {
  TempDb t;
  ASSERT_NO_FATAL_FAILURE(old_db(t, 5, R"sql(
    INSERT INTO vehicles(plate,state,slot,length_m,width_m,job_id,updated_ms) VALUES('OLD-1','parked',NULL,4.4,1.8,3,7);
  )sql"));
  db::Store s(t.path());
  seed_garage(s);
  EXPECT_EQ(s.schema_version(), db::kSchemaVersion);
  ASSERT_TRUE(s.vehicle("OLD-1"));
  EXPECT_FALSE(s.vehicle("OLD-1")->position);
  const api::Pose2 at{11.725, 50.280, -1.557};
  s.write([&](db::Tx& tx) {
    tx.put_vehicle({"NEW-1", api::VehicleState::parked, "S2", {4.6, 1.85}, 4, 0, at});
    auto v = tx.vehicle("NEW-1");
    ASSERT_TRUE(v && v->position);
    v->state = api::VehicleState::retrieving;  // a retrieve keeps it
    tx.put_vehicle(*v);
  });
  const auto v = s.vehicle("NEW-1");
  ASSERT_TRUE(v && v->position);
  EXPECT_EQ(v->state, api::VehicleState::retrieving);
  EXPECT_DOUBLE_EQ(v->position->x, at.x);
  EXPECT_DOUBLE_EQ(v->position->y, at.y);
  EXPECT_DOUBLE_EQ(v->position->theta, at.theta);
  s.write([&](db::Tx& tx) { tx.put_vehicle({"NEW-1", api::VehicleState::retrieved, "", {4.6, 1.85}, 5, 0}); });
  EXPECT_FALSE(s.vehicle("NEW-1")->position);  // put_vehicle writes every field
  EXPECT_FALSE(s.vehicles({"NEW-1"})[0]->position);
}

// Version 7 records each car's mass on its job, its vehicle record and a
// stranded car's record; rows from before it read 0 (not recorded: the
// server then assumes the mass from the car's size).
TEST(Store, MigratesFromVersionSixAndRecordsEachCarsMass) {
  TempDb t;
  ASSERT_NO_FATAL_FAILURE(old_db(t, 6, R"sql(
    INSERT INTO bays(id,kind,x,y,theta) VALUES('E1','entry',0,0,0);
    INSERT INTO jobs(kind,plate,state,bay,car_length_m,car_width_m,created_ms,updated_ms)
      VALUES('park','OLD-1','done','E1',4.4,1.8,1,2);
    INSERT INTO vehicles(plate,state,slot,length_m,width_m,job_id,updated_ms) VALUES('OLD-1','parked',NULL,4.4,1.8,1,7);
  )sql"));
  db::Store s(t.path());
  seed_garage(s);
  EXPECT_EQ(s.schema_version(), db::kSchemaVersion);
  EXPECT_EQ(s.job(1)->car.mass_kg, 0.0);
  EXPECT_EQ(s.vehicle("OLD-1")->car.mass_kg, 0.0);
  api::JobView heavy = park("SUV-1");
  heavy.car = {5.0, 1.95, 2300.0};
  int64_t id = 0;
  s.write([&](db::Tx& tx) {
    id = tx.insert_job(heavy);
    tx.put_vehicle({"SUV-1", api::VehicleState::parking, "", heavy.car, id, 0});
    tx.put_stranded({"SUV-1", std::nullopt, heavy.car, "R1", "R2", id, 0});
  });
  EXPECT_DOUBLE_EQ(s.job(id)->car.mass_kg, 2300.0);
  EXPECT_DOUBLE_EQ(s.vehicle("SUV-1")->car.mass_kg, 2300.0);
  ASSERT_EQ(s.stranded_cars().size(), 1u);
  EXPECT_DOUBLE_EQ(s.stranded_cars()[0].car.mass_kg, 2300.0);
}

// Version 8 gives tokens an optional expiry; a token issued before it keeps
// none (it never expires) and keeps its id, role and label.
TEST(Store, MigratesFromVersionSevenAndTokensIssuedBeforeNeverExpire) {
  TempDb t;
  ASSERT_NO_FATAL_FAILURE(old_db(t, 7, R"sql(
    INSERT INTO api_tokens(token_hash,role,label,created_ms) VALUES('old-hash','operator','kiosk-1',5);
  )sql"));
  db::Store s(t.path());
  EXPECT_EQ(s.schema_version(), db::kSchemaVersion);
  const auto old = s.find_token("old-hash");
  ASSERT_TRUE(old);
  EXPECT_EQ(old->id, 1);
  EXPECT_EQ(old->role, "operator");
  EXPECT_EQ(old->label, "kiosk-1");
  EXPECT_EQ(old->created_ms, 5);
  EXPECT_FALSE(old->expires_ms);
}

TEST(Store, TokensAreListedWithTheirExpiryAndDeletedById) {
  TempDb t;
  db::Store s(t.path());
  constexpr int64_t kLifetimeMs = 3'600'000;  // any; counted from the token's creation
  int64_t forever = 0, expiring = 0;
  s.write([&](db::Tx& tx) {
    forever = tx.add_token("h1", "admin", "ops");
    expiring = tx.add_token("h2", "viewer", "", kLifetimeMs);
  });
  EXPECT_GT(expiring, forever);
  auto all = s.tokens();
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0].id, forever);
  EXPECT_FALSE(all[0].expires_ms);
  EXPECT_EQ(all[1].id, expiring);
  EXPECT_EQ(all[1].expires_ms, all[1].created_ms + kLifetimeMs);
  EXPECT_EQ(s.token(expiring)->role, "viewer");
  EXPECT_EQ(s.find_token("h2")->expires_ms, all[1].expires_ms);
  EXPECT_THROW(s.write([&](db::Tx& tx) { tx.add_token("h3", "root", ""); }), db::StoreError);
  EXPECT_THROW(s.write([&](db::Tx& tx) { tx.add_token("h3", "viewer", "", 0); }), db::StoreError);
  EXPECT_EQ(s.tokens().size(), 2u);
  bool gone = false, again = true;
  s.write([&](db::Tx& tx) {
    gone = tx.delete_token(forever);
    again = tx.delete_token(forever);
  });
  EXPECT_TRUE(gone);
  EXPECT_FALSE(again);
  EXPECT_FALSE(s.find_token("h1"));
  EXPECT_FALSE(s.token(forever));
  ASSERT_EQ(s.tokens().size(), 1u);
}

TEST(Store, ReadsSeveralVehiclesInOneGo) {
  TempDb t;
  db::Store s(t.path());
  seed_garage(s);
  s.write([&](db::Tx& tx) {
    tx.put_vehicle({"V-1", api::VehicleState::parked, "S1", {4.4, 1.8}, 0, 0});
    tx.put_vehicle({"V-2", api::VehicleState::retrieving, "", {4.0, 1.7}, 0, 0});
  });
  const auto v = s.vehicles({"V-2", "NONE", "V-1", "V-2"});
  ASSERT_EQ(v.size(), 4u);
  ASSERT_TRUE(v[0] && v[2] && v[3]);
  EXPECT_FALSE(v[1]);
  EXPECT_EQ(v[0]->state, api::VehicleState::retrieving);
  EXPECT_EQ(v[2]->slot, "S1");
  EXPECT_EQ(v[3]->plate, "V-2");
  EXPECT_TRUE(s.vehicles({}).empty());
}

TEST(Store, StrandedCarsAreRecordedMovedAndCleared) {
  TempDb t;
  {
    db::Store s(t.path());
    s.write([&](db::Tx& tx) {
      tx.put_stranded({"ST-1", api::Pose2{3, 4, 0.5}, {4.5, 1.8}, "R1", "R2", 0, 0});
      tx.put_stranded({"ST-2", std::nullopt, {4.0, 1.7}, "", "", 0, 0});
    });
    s.write([&](db::Tx& tx) {  // the pair holding it moved
      auto c = tx.stranded("ST-1");
      ASSERT_TRUE(c);
      c->pose = api::Pose2{5, 6, 0.7};
      tx.put_stranded(*c);
    });
  }
  db::Store s(t.path());  // survives a reopen
  auto cars = s.stranded_cars();
  ASSERT_EQ(cars.size(), 2u);
  const auto& c = cars[0].plate == "ST-1" ? cars[0] : cars[1];
  ASSERT_TRUE(c.pose);
  EXPECT_DOUBLE_EQ(c.pose->x, 5);
  EXPECT_DOUBLE_EQ(c.pose->y, 6);
  EXPECT_DOUBLE_EQ(c.pose->theta, 0.7);
  EXPECT_EQ(c.leader, "R1");
  EXPECT_EQ(c.follower, "R2");
  EXPECT_GT(c.since_ms, 0);
  bool gone = false, again = true;
  s.write([&](db::Tx& tx) {
    gone = tx.delete_stranded("ST-1");
    again = tx.delete_stranded("ST-1");
  });
  EXPECT_TRUE(gone);
  EXPECT_FALSE(again);
  cars = s.stranded_cars();
  ASSERT_EQ(cars.size(), 1u);
  EXPECT_EQ(cars[0].plate, "ST-2");
}

TEST(Store, RefusesNewerSchema) {
  TempDb t;
  { db::Store s(t.path()); }
  sqlite3* d = nullptr;
  sqlite3_open(t.path().c_str(), &d);
  sqlite3_exec(d, "PRAGMA user_version=99", nullptr, nullptr, nullptr);
  sqlite3_close(d);
  EXPECT_THROW(db::Store s(t.path()), db::StoreError);
}

TEST(Store, JobStateChangeWritesEventInSameTransaction) {
  TempDb t;
  db::Store s(t.path());
  seed_garage(s);
  int64_t id = 0;
  s.write([&](db::Tx& tx) { id = tx.insert_job(park("AB-1")); });
  s.write([&](db::Tx& tx) {
    tx.set_job_state(id, api::JobState::queued, api::JobState::planning, "");
  });
  auto ev = s.job_events(id);
  ASSERT_EQ(ev.size(), 2u);
  EXPECT_FALSE(ev[0].from);
  EXPECT_EQ(ev[1].from, api::JobState::queued);
  EXPECT_EQ(ev[1].to, api::JobState::planning);
  EXPECT_EQ(s.job(id)->state, api::JobState::planning);
}

TEST(Store, InvalidTransitionThrowsAndRollsBack) {
  TempDb t;
  db::Store s(t.path());
  seed_garage(s);
  int64_t id = 0;
  s.write([&](db::Tx& tx) { id = tx.insert_job(park("AB-1")); });
  // queued -> lifting skips states.
  EXPECT_THROW(s.write([&](db::Tx& tx) {
                 tx.set_job_state(id, api::JobState::queued, api::JobState::lifting, "");
               }),
               db::StoreError);
  // Wrong "from": the job is queued, not planning. The earlier write in the
  // same transaction must roll back too.
  EXPECT_THROW(s.write([&](db::Tx& tx) {
                 tx.set_job_progress(id, 0.5);
                 tx.set_job_state(id, api::JobState::planning, api::JobState::approaching, "");
               }),
               db::StoreError);
  EXPECT_EQ(s.job(id)->state, api::JobState::queued);
  EXPECT_EQ(s.job(id)->progress, 0);
  EXPECT_EQ(s.job_events(id).size(), 1u);
}

TEST(Store, FiltersAndPaginatesJobs) {
  TempDb t;
  db::Store s(t.path());
  seed_garage(s);
  s.write([&](db::Tx& tx) {
    for (int i = 0; i < 7; ++i) tx.insert_job(park("P-" + std::to_string(i)));
  });
  s.write([&](db::Tx& tx) { tx.set_job_state(3, api::JobState::queued, api::JobState::cancelled, "x"); });
  db::JobFilter f;
  f.limit = 3;
  auto p1 = s.jobs(f);
  ASSERT_EQ(p1.size(), 3u);
  f.after_id = p1.back().id;
  auto p2 = s.jobs(f);
  ASSERT_EQ(p2.size(), 3u);
  EXPECT_EQ(p2.front().id, 4);
  f.after_id = 0;
  f.state = api::JobState::cancelled;
  auto c = s.jobs(f);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].id, 3);
  EXPECT_EQ(s.unfinished_jobs().size(), 6u);
}

TEST(Store, SlotsVehiclesTokensRobots) {
  TempDb t;
  db::Store s(t.path());
  seed_garage(s);
  seed_garage(s);  // idempotent
  EXPECT_EQ(s.slots().size(), 2u);
  EXPECT_EQ(s.bays().size(), 2u);
  s.write([&](db::Tx& tx) {
    tx.set_slot("S1", api::SlotState::occupied, "AB-1", 0);
    tx.put_vehicle({"AB-1", api::VehicleState::parked, "S1", {4.4, 1.8}, 0, 0});
    tx.add_token("h1", "operator", "kiosk");
    tx.put_robot_secret("R1", "sekrit");
    EXPECT_THROW(tx.add_token("h2", "root", ""), db::StoreError);
    EXPECT_THROW(tx.set_slot("NOPE", api::SlotState::free, "", 0), db::StoreError);
  });
  // Re-syncing the garage keeps slot state.
  seed_garage(s);
  EXPECT_EQ(s.slots()[0].state, api::SlotState::occupied);
  EXPECT_EQ(s.vehicle("AB-1")->slot, "S1");
  EXPECT_FALSE(s.vehicle("ZZ"));
  EXPECT_EQ(s.find_token("h1")->label, "kiosk");
  EXPECT_FALSE(s.find_token("h2"));
  EXPECT_EQ(*s.robot_secret("R1"), "sekrit");
  s.note_robot_pose("R1", {1, 2, 3});
  ASSERT_EQ(s.robots().size(), 1u);
  EXPECT_DOUBLE_EQ(s.robots()[0].last_pose.y, 2);
}

TEST(Store, CommittedWritesSurviveReopen) {
  TempDb t;
  {
    db::Store s(t.path());
    seed_garage(s);
    s.write([&](db::Tx& tx) {
      for (int i = 0; i < 100; ++i) tx.insert_job(park("Q-" + std::to_string(i)));
    });
  }
  db::Store s(t.path());
  EXPECT_EQ(s.unfinished_jobs().size(), 100u);
}

TEST(Store, TelemetryIsBoundedPerJobAndRobotAndIgnoresRepeats) {
  TempDb t;
  db::Store s(t.path());
  seed_garage(s);
  std::int64_t id = 0;
  s.write([&](db::Tx& tx) { id = tx.insert_job(park("TEL-1")); });
  std::vector<db::TelemetryRow> rows;
  for (int i = 0; i < 8; ++i) rows.push_back({"", "", 0.05 * i, 1.0 * i, 2.0, 0.1, 3.0, 4.0, 0.5});
  EXPECT_EQ(s.add_telemetry(id, "R1", "leader", rows, 5), 5u);       // the cap
  EXPECT_EQ(s.add_telemetry(id, "R1", "leader", rows, 5), 0u);       // full
  EXPECT_EQ(s.add_telemetry(id, "R2", "follower", {rows[0], rows[1]}, 5), 2u);  // per robot
  EXPECT_EQ(s.add_telemetry(id, "R2", "follower", {rows[1], rows[2]}, 5), 1u);  // a repeat is ignored
  EXPECT_THROW(s.add_telemetry(id, "R2", "pilot", rows, 5), db::StoreError);
  const auto back = s.telemetry(id);
  ASSERT_EQ(back.size(), 8u);
  EXPECT_EQ(back[0].robot, "R1");
  EXPECT_EQ(back[0].role, "leader");
  EXPECT_DOUBLE_EQ(back[4].clock_s, 0.2);
  EXPECT_DOUBLE_EQ(back[4].fx, 4.0);
  EXPECT_EQ(back[5].robot, "R2");
  EXPECT_EQ(count(t.path(), "SELECT COUNT(*) FROM job_telemetry"), 8);
  EXPECT_TRUE(s.telemetry(id + 1).empty());
}

namespace {
std::int64_t file_size(const std::string& path) {
  std::error_code ec;
  const auto n = fs::file_size(path, ec);
  return ec ? 0 : static_cast<std::int64_t>(n);
}
/// A WAL frame: a page of SQLite's default size (the store keeps it) and its header.
constexpr std::int64_t kFrameBytes = 4096 + 24;
/// One job inserted alone: the job, its event, their indexes and sequence,
/// about 8 pages; 32 leave room for b-tree splits.
constexpr std::int64_t kOneJobCommitBytes = 32 * kFrameBytes;
}  // namespace

// The WAL is emptied once it reaches its limit, before the next write, even
// when writes never pause (a PASSIVE checkpoint alone never lets it start over).
TEST(Store, WalStaysUnderItsLimitPlusOneCommitWhileWritesNeverPause) {
  TempDb t;
  db::Store::Options o;
  o.wal_limit_bytes = 64 * 1024;  // small, so that a few hundred writes cross it often
  db::Store s(t.path(), o);
  seed_garage(s);
  constexpr int kWrites = 400;    // ~3,200 pages of WAL without checkpoints: 50 limits
  const std::int64_t bound = o.wal_limit_bytes + kOneJobCommitBytes;
  std::int64_t most = 0;
  for (int i = 0; i < kWrites; ++i) {
    s.write([&](db::Tx& tx) { tx.insert_job(park("W-" + std::to_string(i))); });
    most = std::max(most, file_size(t.path() + "-wal"));
  }
  EXPECT_LE(most, bound);
  EXPECT_GT(most, 0);
  EXPECT_EQ(s.unfinished_jobs().size(), static_cast<std::size_t>(kWrites));
}

// The background checkpoint copies the WAL into the database (its
// connection has to have read the database first, or it does nothing).
TEST(Store, TheBackgroundCheckpointCopiesTheWalIntoTheDatabase) {
  TempDb t;
  db::Store::Options o;
  o.checkpoint_interval_ms = 20;
  db::Store s(t.path(), o);
  seed_garage(s);
  const std::int64_t before = file_size(t.path());
  s.write([&](db::Tx& tx) {
    for (int i = 0; i < 200; ++i) tx.insert_job(park("C-" + std::to_string(i)));
  });
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (file_size(t.path()) <= before && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_GT(file_size(t.path()), before) << "no checkpoint copied the WAL into the database";
}
