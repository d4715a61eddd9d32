#include "telemetry_writer.hpp"

#include <spdlog/spdlog.h>

#include "telemetry.hpp"

namespace icart::server {
namespace rp = api::robot;

TelemetryWriter::TelemetryWriter(db::Store& store, std::size_t max_queue)
    : store_(store), max_queue_(max_queue), worker_([this] { loop(); }) {}

TelemetryWriter::~TelemetryWriter() { stop(); }

void TelemetryWriter::push(const std::string& robot, rp::Telemetry t) {
  {
    std::lock_guard lk(mu_);
    if (!stopping_ && q_.size() < max_queue_) {
      q_.emplace_back(robot, std::move(t));
      cv_.notify_one();
      return;
    }
  }
  dropped += t.samples.size();
}

void TelemetryWriter::stop() {
  {
    std::lock_guard lk(mu_);
    if (stopping_) return;
    stopping_ = true;
  }
  cv_.notify_all();
  if (worker_.joinable()) worker_.join();
}

void TelemetryWriter::loop() {
  std::unique_lock lk(mu_);
  for (;;) {
    cv_.wait(lk, [this] { return stopping_ || !q_.empty(); });
    if (q_.empty()) return;  // stopping, all written
    auto item = std::move(q_.front());
    q_.pop_front();
    lk.unlock();
    try {
      write(item.first, item.second);
    } catch (const std::exception& e) {
      dropped += item.second.samples.size();
      spdlog::warn("telemetry of robot {} for job {} not stored: {}", item.first, item.second.job_id, e.what());
    }
    lk.lock();
  }
}

void TelemetryWriter::write(const std::string& robot, const rp::Telemetry& t) {
  if (t.samples.empty()) return;
  const auto job = store_.job(t.job_id);
  const bool role_ok = job && ((t.role == rp::Role::leader && job->leader == robot) ||
                               (t.role == rp::Role::follower && job->follower == robot));
  // From the lift on: the queue may be behind, so the job may have moved on
  // (or ended) since the robot sent it; before the lift there is no transport.
  const auto st = job ? job->state : api::JobState::queued;
  const bool before_lift = st == api::JobState::queued || st == api::JobState::planning ||
                           st == api::JobState::approaching || st == api::JobState::docking;
  if (!role_ok || before_lift) {
    ++refused;
    dropped += t.samples.size();
    return;
  }
  std::vector<db::TelemetryRow> rows;
  rows.reserve(t.samples.size());
  for (const auto& s : t.samples) {
    rows.push_back(db::TelemetryRow{robot, std::string(rp::to_string(t.role)), s.clock_s, s.fx, s.fy, s.mz,
                                    s.x, s.y, s.theta});
  }
  const std::size_t n = store_.add_telemetry(t.job_id, robot, rows.front().role, rows, kMaxTelemetryPerRobot);
  stored += n;
  dropped += rows.size() - n;
}

}  // namespace icart::server
