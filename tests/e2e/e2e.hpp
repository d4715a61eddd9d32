#pragma once
// Support for the end-to-end tests: a garage brought up by icart::launch
// (real icart-server, icart-sim --garage in lockstep and icart-agent
// processes on 127.0.0.1), read-only SQLite queries on the server's DB
// file, and the tolerance checks. Waits are hang guards in wall time;
// nothing is asserted on wall-clock durations.
#include "icart/launch/garage.hpp"
#include "icart/layout/layout.hpp"

#include <array>
#include <gtest/gtest.h>
#include <sqlite3.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <map>
#include <set>
#include <string>
#include <thread>
#include <vector>

namespace icart::e2e {

using namespace std::chrono_literals;

inline std::string source(const std::string& rel) {
  const char* s = std::getenv("ICART_SOURCE_DIR");
  return std::string(s ? s : ".") + "/" + rel;
}

inline launch::GarageOptions options(const std::string& garage, std::vector<std::string> pairs) {
  launch::GarageOptions o;
  o.garage_file = source(garage);
  o.pairs = std::move(pairs);
  o.remove_run_dir = std::getenv("ICART_E2E_KEEP") == nullptr;  // ICART_E2E_KEEP=1 keeps DB and logs
  // Heartbeats are wall-clock; on a loaded 2-core machine a starved agent
  // thread can miss 2 s of them. A killed agent is still seen at once (its
  // connection closes), so a longer timeout only removes false deaths.
  o.server_args = {"--heartbeat-timeout-ms", "10000"};
  return o;
}

/// Read-only queries on the server's DB file (WAL: safe while it runs).
class Db {
 public:
  explicit Db(const std::string& path) {
    if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK)
      throw std::runtime_error("cannot open " + path);
    sqlite3_busy_timeout(db_, 5000);
  }
  ~Db() { sqlite3_close(db_); }
  Db(const Db&) = delete;
  Db& operator=(const Db&) = delete;
  using Row = std::map<std::string, std::string>;
  std::vector<Row> query(const std::string& sql) const {
    sqlite3_stmt* st = nullptr;
    if (sqlite3_prepare_v2(db_, sql.c_str(), -1, &st, nullptr) != SQLITE_OK)
      throw std::runtime_error(std::string("sql: ") + sqlite3_errmsg(db_) + ": " + sql);
    std::vector<Row> out;
    while (sqlite3_step(st) == SQLITE_ROW) {
      Row r;
      for (int i = 0; i < sqlite3_column_count(st); ++i) {
        const auto* t = sqlite3_column_text(st, i);
        r[sqlite3_column_name(st, i)] = t ? reinterpret_cast<const char*>(t) : "";
      }
      out.push_back(std::move(r));
    }
    sqlite3_finalize(st);
    return out;
  }
  Row one(const std::string& sql) const {
    auto v = query(sql);
    return v.empty() ? Row{} : v.front();
  }

 private:
  sqlite3* db_ = nullptr;
};

/// A column of a row, "" if the row is empty (e.g. no such vehicle).
inline std::string col(const Db::Row& r, const std::string& k) {
  auto it = r.find(k);
  return it == r.end() ? "" : it->second;
}

inline std::string q(const std::string& s) { return "'" + s + "'"; }

using launch::wait_until;

inline double angle_diff(double a, double b) { return std::remainder(a - b, 2 * M_PI); }

/// The car stands at the pose within within_m and within_deg (5 cm, 2 degrees), on its tyres.
inline ::testing::AssertionResult car_at(const launch::SimStatus& s, const std::string& id, const layout::Pose2& p,
                                         const std::string& where, double within_m = 0.05, double within_deg = 2.0) {
  const launch::SimCar* c = s.car(id);
  if (!c) return ::testing::AssertionFailure() << "the simulator has no car " << id;
  const double d = std::hypot(c->x - p.x, c->y - p.y);
  const double a = std::abs(angle_diff(c->theta, p.theta)) * 180 / M_PI;
  if (d > within_m || a > within_deg || c->carried)
    return ::testing::AssertionFailure() << id << " at (" << c->x << ", " << c->y << ", " << c->theta * 180 / M_PI
                                         << " deg), " << where << " at (" << p.x << ", " << p.y << ", "
                                         << p.theta * 180 / M_PI << " deg): " << d * 100 << " cm, " << a << " deg"
                                         << (c->carried ? ", still carried" : "");
  return ::testing::AssertionSuccess() << d * 100 << " cm, " << a << " deg";
}

/// The real cars the whole-garage tests carry, in turn: a sedan, a kei car
/// and a large SUV (docs/garage-format.md's classes).
struct CarClass {
  double length, width, mass_kg;
};
inline constexpr std::array<CarClass, 3> kCarMix{{{4.7, 1.8, 1500.0}, {3.4, 1.48, 800.0}, {5.0, 1.9, 2300.0}}};

/// Drives a car into a bay and submits its park; the job id (0 on failure,
/// with a test failure: the car refused by the simulator or the park by the
/// server, as the message says).
inline std::int64_t arrive_and_park(const launch::Garage& g, const std::string& plate, const std::string& bay,
                                    double length = 4.6, double width = 1.85, double mass_kg = 0) {
  const auto s = g.arrive_and_park(plate, bay, length, width, mass_kg);
  EXPECT_EQ(s.status, 201) << s.body;
  return s.job ? s.job->id : 0;
}

/// Every robot's and car's pose now and after `wall` of wall time, as a
/// check that nothing moves (returns the largest displacement, metres).
inline double max_motion(const launch::SimStatus& a, const launch::SimStatus& b) {
  double m = 0;
  for (const auto& ra : a.robots)
    for (const auto& rb : b.robots)
      if (ra.id == rb.id) m = std::max(m, std::hypot(ra.x - rb.x, ra.y - rb.y));
  for (const auto& ca : a.cars)
    if (const auto* cb = b.car(ca.id)) m = std::max(m, std::hypot(ca.x - cb->x, ca.y - cb->y));
  return m;
}

inline std::string contacts_text(const launch::SimStatus& s) {
  std::string out;
  for (const auto& c : s.contacts) out += "t=" + std::to_string(c.t) + " " + c.a + "/" + c.b + "; ";
  return out;
}

}  // namespace icart::e2e
