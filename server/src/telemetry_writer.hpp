#pragma once
// Stores the telemetry robots send during transports (api::robot::Telemetry)
// off the I/O threads and the engine strand: the gateway hands each message
// to push(), a worker thread checks it against the job as stored (the robot
// is the job's leader or follower in that role, and the job got to its lift:
// it may have moved on since, the queue can be behind) and writes it in one transaction,
// at most kMaxTelemetryPerRobot rows per job and robot. The queue is bounded;
// what does not fit is dropped and counted (telemetry is a diagnostic, never
// a reason to slow the robots' session down).
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>
#include <thread>

#include "icart/api/robot_protocol.hpp"
#include "icart/db/store.hpp"

namespace icart::server {

class TelemetryWriter {
 public:
  explicit TelemetryWriter(db::Store& store, std::size_t max_queue = 256);
  ~TelemetryWriter();
  TelemetryWriter(const TelemetryWriter&) = delete;
  TelemetryWriter& operator=(const TelemetryWriter&) = delete;

  /// Any thread; never blocks on the database.
  void push(const std::string& robot, api::robot::Telemetry t);
  /// Writes what is queued, then stops the worker (idempotent).
  void stop();

  std::atomic<std::uint64_t> stored{0};   ///< samples written
  std::atomic<std::uint64_t> dropped{0};  ///< samples not kept: queue full, over the bound, repeats
  std::atomic<std::uint64_t> refused{0};  ///< messages not from the job's robot in its role, or no car carried

 private:
  void loop();
  void write(const std::string& robot, const api::robot::Telemetry& t);

  db::Store& store_;
  std::size_t max_queue_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::pair<std::string, api::robot::Telemetry>> q_;
  bool stopping_ = false;
  std::thread worker_;
};

}  // namespace icart::server
