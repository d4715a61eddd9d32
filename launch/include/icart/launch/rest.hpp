#pragma once
/// @file A small blocking HTTP/1.1 client for the garage server's REST API
/// on 127.0.0.1 (one connection per request, Content-Length framing), with
/// typed helpers for the job routes. Bodies are JSON text; the job helpers
/// parse what the demo and the tests need.
#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace icart::launch {

struct HttpReply {
  int status = 0;    ///< 0: no answer (connection refused, closed, timed out)
  std::string body;
  std::string error; ///< why there was no answer (status 0)
  bool ok() const noexcept { return status >= 200 && status < 300; }
};

/// A job as GET /api/v1/jobs/{id} shows it (the fields a client needs).
struct JobInfo {
  std::int64_t id = 0;
  std::string kind, plate, state, reason, bay, slot, leader, follower;
  double progress = 0;
  bool terminal() const noexcept { return state == "done" || state == "failed" || state == "cancelled"; }
};

/// The answer to a submission: the job on 201, else the error's code/field.
struct Submitted {
  int status = 0;
  std::optional<JobInfo> job;
  std::string error_code, error_field, body;
};

class RestClient {
 public:
  RestClient(std::string host, int port, std::string token,
             std::chrono::milliseconds timeout = std::chrono::milliseconds(30000));

  /// One request; `token` overrides the client's ("-" sends no Authorization).
  HttpReply request(const std::string& method, const std::string& target, const std::string& body = "",
                    const std::optional<std::string>& token = std::nullopt) const;
  /// Sends these exact bytes and reads one response (for malformed requests).
  HttpReply raw(const std::string& bytes) const;

  /// mass_kg 0: not declared.
  Submitted submit_park(const std::string& plate, double length_m, double width_m, const std::string& entry_bay,
                        const std::string& slot = "", double mass_kg = 0) const;
  Submitted submit_retrieve(const std::string& plate, const std::string& exit_bay) const;
  Submitted submit(const std::string& body_json) const;
  HttpReply cancel(std::int64_t id) const;
  /// The job, or nullopt if the server did not answer 200.
  std::optional<JobInfo> job(std::int64_t id) const;
  /// Every job (follows next_cursor).
  std::vector<JobInfo> jobs() const;
  /// Polls until the job is done, failed or cancelled; nullopt on timeout.
  std::optional<JobInfo> wait_job(std::int64_t id, std::chrono::milliseconds timeout) const;
  /// Polls until the job has reached `state` (or a later one, or ended).
  std::optional<JobInfo> wait_state(std::int64_t id, const std::string& state, std::chrono::milliseconds timeout) const;

  int port() const noexcept { return port_; }

 private:
  std::string host_;
  int port_;
  std::string token_;
  std::chrono::milliseconds timeout_;
};

/// Parses one job JSON object (a JobView, or {"job":...,"events":...}).
std::optional<JobInfo> parse_job(const std::string& json);
/// The order of the normal course: queued 0 ... done 8; failed/cancelled 9; unknown -1.
int job_state_rank(const std::string& state);

}  // namespace icart::launch
