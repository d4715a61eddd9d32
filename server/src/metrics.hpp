#pragma once
// Counters exported at GET /metrics (Prometheus text format 0.0.4).
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <string>

namespace icart::db {
class Store;
}

namespace icart::server {

/// Why a robot's message was refused (Engine::robot_message).
enum class RobotRefusal : std::size_t {
  stale_session,   ///< from a session another one has replaced
  not_assigned,    ///< about a job the robot is neither leader nor follower of
  wrong_step,      ///< about a step it was not sent, or no longer waits for
  job_not_active,  ///< about a job that is not under way (ended, or never started)
};
inline constexpr std::size_t kRobotRefusals = 4;
const char* to_string(RobotRefusal r) noexcept;

/// The listeners, as the connection counters are indexed.
inline constexpr std::size_t kListenerHttp = 0, kListenerTcp = 1, kListenerRobots = 2, kListeners = 3;
const char* listener_name(std::size_t listener) noexcept;

struct Metrics {
  static constexpr std::array<double, 10> kBucketsMs = {0.5, 1, 2, 5, 10, 20, 50, 100, 500, 2000};

  std::atomic<std::uint64_t> http_requests{0};
  std::atomic<std::uint64_t> http_2xx{0}, http_4xx{0}, http_5xx{0};
  std::atomic<std::uint64_t> http_open{0};
  std::atomic<std::uint64_t> http_rejected_conn{0};
  std::atomic<std::uint64_t> tcp_requests{0};
  using PerListener = std::array<std::atomic<std::uint64_t>, kListeners>;
  PerListener conn_open{}, conn_accepted{}, conn_evicted{};  ///< by listener
  PerListener conn_refused_address{}, conn_refused_full{};  ///< over the per-address limit / at the cap
  std::atomic<std::uint64_t> reserve_refused{0};  ///< HTTP requests refused in the reserve
  std::atomic<std::uint64_t> sse_refused_total{0}, sse_refused_token{0};  ///< over the stream limits
  std::atomic<std::uint64_t> jobs_submitted{0};
  std::atomic<std::uint64_t> jobs_rejected{0};
  std::atomic<std::uint64_t> commit_batches{0};
  std::atomic<std::uint64_t> commit_batch_items{0};
  std::atomic<std::uint64_t> robots_connected{0};
  std::atomic<std::uint64_t> robots_dead_total{0};
  std::atomic<std::uint64_t> robot_auth_failures{0};
  std::array<std::atomic<std::uint64_t>, kRobotRefusals> robot_messages_refused{};  ///< by RobotRefusal
  std::atomic<std::uint64_t> sse_clients{0};
  std::atomic<std::uint64_t> plans_ok{0}, plans_failed{0};
  std::atomic<std::uint64_t> plans_blocked{0};  ///< plans blocked by other jobs (the job waits)
  std::atomic<std::uint64_t> steps_late{0};             ///< steps that started behind their plan
  std::atomic<std::uint64_t> steps_late_unreserved{0};  ///< ... whose reservations were not re-timed
  std::atomic<std::uint64_t> steps_held{0};  ///< ... held at rest until a re-timing was clear
  std::array<std::atomic<std::uint64_t>, kBucketsMs.size() + 1> latency{};
  std::atomic<std::uint64_t> latency_sum_us{0};

  void observe_status(int status) {
    ++http_requests;
    if (status < 300) ++http_2xx;
    else if (status < 500) ++http_4xx;
    else ++http_5xx;
  }
  void observe_latency_us(std::uint64_t us) {
    latency_sum_us += us;
    std::size_t i = 0;
    while (i < kBucketsMs.size() && static_cast<double>(us) > kBucketsMs[i] * 1000.0) ++i;
    ++latency[i];
  }
  std::string render(db::Store& store) const;
};

}  // namespace icart::server
