#pragma once
// A test robot that speaks the robot protocol on its own thread and
// completes each step at once (it jumps to the end of each trajectory).
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "robot_client.hpp"

namespace icart::test {
using nlohmann::json;

/// A test robot on its own thread. `hold` names a step kind it will not
/// complete ("" completes everything); `go_silent_on` a step kind on which
/// it stops sending anything (to be declared dead).
class TestRobot {
 public:
  TestRobot(unsigned short port, std::string id, std::string secret, json home, bool report_clock = false)
      : id_(std::move(id)), secret_(std::move(secret)), home_(std::move(home)), rc_(port),
        report_clock_(report_clock) {
    auto res = rc_.authenticate(id_, secret_);
    if (!res || !res->ok) throw std::runtime_error("robot auth failed");
    x_ = home_["x"];
    y_ = home_["y"];
    th_ = home_["theta"];
    report(rp::RobotMode::idle);
    thread_ = std::thread([this] { loop(); });
  }
  ~TestRobot() {
    stop_ = true;
    thread_.join();
  }
  std::string hold;
  std::string go_silent_on;
  /// While it holds a transport: send telemetry for it as fast as it can
  /// (each message one write transaction on the server).
  std::atomic<bool> flood_telemetry{false};
  std::atomic<std::int64_t> telemetry_sent{0};
  /// Robot clock: each path step takes this much longer than planned (the
  /// robot finishes late), so the job falls behind its plan.
  std::atomic<double> extra_s{0.0};
  /// Where it reports itself after its transport (x, y, theta), instead of
  /// its trajectory's end: a robot docked beside a car set down off its
  /// slot's centre.
  std::optional<std::array<double, 3>> after_transport;
  /// The robot's clock when it completed each step.
  std::vector<double> completed_at() {
    std::lock_guard lk(mu_);
    return done_at_;
  }

  /// Sends a message of the test's own on this robot's session (a robot
  /// that misbehaves), between the loop's own messages.
  void send(const rp::Message& m) {
    std::lock_guard lk(send_mu_);
    rc_.send(m);
  }

  std::vector<rp::StepAssign> steps() {
    std::lock_guard lk(mu_);
    return steps_;
  }
  /// When each of steps() arrived.
  std::vector<std::chrono::steady_clock::time_point> received_at() {
    std::lock_guard lk(mu_);
    return received_at_;
  }
  std::vector<rp::Stop> stops() {
    std::lock_guard lk(mu_);
    return stops_;
  }
  std::vector<rp::RoleAssign> roles() {
    std::lock_guard lk(mu_);
    return roles_;
  }

 private:
  void report(rp::RobotMode mode, std::int64_t job = 0) {
    send(rp::StateReport{{x_, y_, th_}, mode, false, job, "", report_clock_ ? clock_ : -1.0});
  }
  void loop() {
    auto last_hb = std::chrono::steady_clock::now();
    bool silent = false;
    while (!stop_) {
      auto m = rc_.recv(30ms);
      if (!silent && std::chrono::steady_clock::now() - last_hb > 100ms) {
        clock_ += 0.1;  // simulated time also passes while idle
        send(rp::Heartbeat{++seq_, report_clock_ ? clock_ : -1.0});
        last_hb = std::chrono::steady_clock::now();
      }
      if (flood_telemetry && held_.kind == rp::StepKind::transport && held_.job_id != 0) {
        for (int k = 0; k < 4; ++k) {
          rp::Telemetry t{held_.job_id, held_.step_id, held_.role, {}};
          for (int i = 0; i < 250; ++i) t.samples.push_back({tele_clock_ += 0.05, 1, 2, 3, x_, y_, th_});
          send(t);
          ++telemetry_sent;
        }
      }
      if (!m) continue;
      if (auto* s = std::get_if<rp::StepAssign>(&*m)) {
        {
          std::lock_guard lk(mu_);
          steps_.push_back(*s);
          received_at_.push_back(std::chrono::steady_clock::now());
        }
        const std::string kind(rp::to_string(s->kind));
        if (kind == go_silent_on) silent = true;
        if (kind == hold) held_ = *s;
        if (silent || kind == hold) continue;
        if (s->start_s >= 0) clock_ = std::max(clock_, s->start_s);  // it waits for its start
        if (!s->trajectory.empty()) {
          x_ = s->trajectory.back().x;
          y_ = s->trajectory.back().y;
          th_ = s->trajectory.back().theta;
          clock_ += s->trajectory.back().t + extra_s.load();  // the step took its planned (simulated) time
        }
        if (s->kind == rp::StepKind::transport && after_transport) {
          x_ = (*after_transport)[0];
          y_ = (*after_transport)[1];
          th_ = (*after_transport)[2];
        }
        {
          std::lock_guard lk(mu_);
          done_at_.push_back(clock_);
        }
        report(rp::RobotMode::busy, s->job_id);
        send(rp::StepProgress{s->job_id, s->step_id, 0.5});
        send(rp::StepCompleted{s->job_id, s->step_id, report_clock_ ? clock_ : -1.0});
      } else if (auto* st = std::get_if<rp::Stop>(&*m)) {
        std::lock_guard lk(mu_);
        stops_.push_back(*st);
      } else if (auto* r = std::get_if<rp::RoleAssign>(&*m)) {
        std::lock_guard lk(mu_);
        roles_.push_back(*r);
      }
      if (silent) continue;
    }
  }
  std::string id_, secret_;
  json home_;
  RobotClient rc_;
  double x_ = 0, y_ = 0, th_ = 0;
  bool report_clock_ = false;
  double clock_ = 0;
  std::int64_t seq_ = 0;
  std::atomic<bool> stop_{false};
  std::mutex mu_;
  std::mutex send_mu_;
  std::vector<rp::StepAssign> steps_;
  std::vector<std::chrono::steady_clock::time_point> received_at_;
  std::vector<rp::Stop> stops_;
  std::vector<rp::RoleAssign> roles_;
  std::vector<double> done_at_;
  rp::StepAssign held_{};  ///< the step it holds (loop thread only)
  double tele_clock_ = 0;
  std::thread thread_;
};

/// Every robot's pose from GET /api/v1/robots, by id (their homes before any job).
inline json robot_poses(unsigned short http_port, const std::string& token) {
  json out;
  const json all = json::parse(http(http_port, "GET", "/api/v1/robots", token).body);
  for (const auto& r : all["robots"]) out[r["id"].get<std::string>()] = r["pose"];
  return out;
}

/// A fake robot of the test DB (secret "<id>-secret-0123456789") at its pose in `poses`.
inline std::unique_ptr<TestRobot> fake_robot(unsigned short robots_port, const std::string& id, const json& poses,
                                      bool report_clock) {
  return std::make_unique<TestRobot>(robots_port, id, id + "-secret-0123456789", poses[id], report_clock);
}

}  // namespace icart::test
