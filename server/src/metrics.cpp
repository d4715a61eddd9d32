#include "metrics.hpp"

#include <sstream>

#include "icart/db/store.hpp"

namespace icart::server {

const char* to_string(RobotRefusal r) noexcept {
  switch (r) {
    case RobotRefusal::stale_session: return "stale_session";
    case RobotRefusal::not_assigned: return "not_assigned";
    case RobotRefusal::wrong_step: return "wrong_step";
    case RobotRefusal::job_not_active: return "job_not_active";
  }
  return "unknown";
}

std::string Metrics::render(db::Store& store) const {
  std::ostringstream o;
  auto counter = [&](const char* name, const char* help, std::uint64_t v) {
    o << "# HELP " << name << ' ' << help << "\n# TYPE " << name << " counter\n"
      << name << ' ' << v << '\n';
  };
  auto gauge = [&](const char* name, const char* help, std::uint64_t v) {
    o << "# HELP " << name << ' ' << help << "\n# TYPE " << name << " gauge\n"
      << name << ' ' << v << '\n';
  };
  o << "# HELP icart_http_requests_total HTTP requests answered, by status class.\n"
       "# TYPE icart_http_requests_total counter\n";
  o << "icart_http_requests_total{code=\"2xx\"} " << http_2xx << '\n';
  o << "icart_http_requests_total{code=\"4xx\"} " << http_4xx << '\n';
  o << "icart_http_requests_total{code=\"5xx\"} " << http_5xx << '\n';
  gauge("icart_http_connections", "Open HTTP connections.", http_open);
  counter("icart_http_connections_rejected_total", "Connections refused at the limit.",
          http_rejected_conn);
  counter("icart_tcp_requests_total", "Requests on the plain TCP job interface.", tcp_requests);
  counter("icart_jobs_submitted_total", "Jobs acknowledged (committed).", jobs_submitted);
  counter("icart_jobs_rejected_total", "Job submissions refused.", jobs_rejected);
  counter("icart_commit_batches_total", "Group-commit transactions.", commit_batches);
  counter("icart_commit_batch_items_total", "Submissions in group-commit transactions.",
          commit_batch_items);
  gauge("icart_robots_connected", "Authenticated robot sessions.", robots_connected);
  counter("icart_robots_dead_total", "Robots declared dead (missed heartbeats).", robots_dead_total);
  counter("icart_robot_auth_failures_total", "Failed robot authentications.", robot_auth_failures);
  o << "# HELP icart_robot_messages_refused_total Robot messages refused (and not acted on), by reason.\n"
       "# TYPE icart_robot_messages_refused_total counter\n";
  for (std::size_t i = 0; i < kRobotRefusals; ++i) {
    o << "icart_robot_messages_refused_total{reason=\"" << to_string(static_cast<RobotRefusal>(i)) << "\"} "
      << robot_messages_refused[i] << '\n';
  }
  gauge("icart_sse_clients", "Open event streams.", sse_clients);
  counter("icart_plans_ok_total", "Jobs planned.", plans_ok);
  counter("icart_plans_failed_total", "Jobs whose planning failed.", plans_failed);
  counter("icart_plans_blocked_total", "Plans blocked by other jobs (the job waited and was planned again).", plans_blocked);
  counter("icart_steps_late_total", "Steps that started behind their plan (job re-timed).", steps_late);
  counter("icart_steps_late_unreserved_total",
          "Late steps whose reservations the planner could not re-time.", steps_late_unreserved);
  counter("icart_steps_held_total",
          "Late steps held at rest until the planner found a clear re-timing (another job was in the way).",
          steps_held);
  o << "# HELP icart_request_duration_ms Time from request read to response queued.\n"
       "# TYPE icart_request_duration_ms histogram\n";
  std::uint64_t cum = 0;
  for (std::size_t i = 0; i < kBucketsMs.size(); ++i) {
    cum += latency[i];
    o << "icart_request_duration_ms_bucket{le=\"" << kBucketsMs[i] << "\"} " << cum << '\n';
  }
  cum += latency[kBucketsMs.size()];
  o << "icart_request_duration_ms_bucket{le=\"+Inf\"} " << cum << '\n';
  o << "icart_request_duration_ms_sum " << static_cast<double>(latency_sum_us) / 1000.0 << '\n';
  o << "icart_request_duration_ms_count " << cum << '\n';
  o << "# HELP icart_jobs Jobs by state.\n# TYPE icart_jobs gauge\n";
  for (const auto& [state, n] : store.job_counts()) {
    o << "icart_jobs{state=\"" << api::to_string(state) << "\"} " << n << '\n';
  }
  return o.str();
}

}  // namespace icart::server
