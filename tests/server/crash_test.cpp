// SIGKILL during a burst of submissions, then a restart: every job that got
// a 201 is there.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <atomic>
#include <mutex>

#include "harness.hpp"

using namespace icart::test;
using nlohmann::json;

namespace {
/// Bursts submissions from 8 connections, stops the server with `sig` after
/// 600 ms, restarts it, and checks that every job that got a 201 is there.
void burst_then_signal(int sig) {
  TempDir dir;
  const std::string tok = make_token(dir.path / "garage.db", "operator");
  std::map<int64_t, std::string> acked;  // id -> plate
  std::mutex mu;
  {
    ServerProc srv(dir.path);
    std::atomic<bool> go{true};
    std::vector<std::thread> clients;
    for (int c = 0; c < 8; ++c) {
      clients.emplace_back([&, c] {
        try {
          Conn conn(srv.http());
          for (int i = 0; go; ++i) {
            const std::string plate = "K" + std::to_string(c) + "-" + std::to_string(i);
            const std::string body = R"({"kind":"park","plate":")" + plate +
                                     R"(","car":{"length_m":4.2,"width_m":1.8},"entry_bay":"IN1"})";
            if (!conn.send_all(request_text("POST", "/api/v1/jobs", tok, body))) return;
            auto r = read_response(conn, 3s);
            if (!r) return;
            if (r->status == 201) {
              std::lock_guard lk(mu);
              acked[json::parse(r->body)["id"].get<int64_t>()] = plate;
            }
          }
        } catch (...) {
        }
      });
    }
    std::this_thread::sleep_for(600ms);
    if (sig == SIGKILL) {
      srv.kill9();
    } else {
      EXPECT_EQ(srv.terminate(), 0) << "SIGTERM must end the server cleanly";
    }
    go = false;
    for (auto& t : clients) t.join();
  }
  ASSERT_GT(acked.size(), 20u) << "the burst should have been acknowledged in part";
  ServerProc again(dir.path);
  const std::string viewer = make_token(dir.path / "garage.db", "viewer");
  std::size_t found = 0;
  // Page through every job and check each acknowledged one is there, queued.
  std::map<int64_t, std::string> seen;
  int64_t cursor = 0;
  for (;;) {
    auto r = http(again.http(), "GET", "/api/v1/jobs?limit=500&cursor=" + std::to_string(cursor), viewer);
    ASSERT_EQ(r.status, 200);
    auto p = json::parse(r.body);
    for (const auto& j : p["jobs"]) seen[j["id"].get<int64_t>()] = j["plate"];
    if (p["next_cursor"].is_null()) break;
    cursor = p["next_cursor"];
  }
  for (const auto& [id, plate] : acked) {
    auto it = seen.find(id);
    if (it != seen.end() && it->second == plate) ++found;
    else ADD_FAILURE() << "acknowledged job " << id << " (" << plate << ") is missing";
  }
  EXPECT_EQ(found, acked.size());
}
}  // namespace

TEST(Crash, EveryAcknowledgedJobSurvivesSigkill) { burst_then_signal(SIGKILL); }

TEST(Crash, SigtermDuringABurstExitsCleanlyAndKeepsEveryAcknowledgedJob) { burst_then_signal(SIGTERM); }
