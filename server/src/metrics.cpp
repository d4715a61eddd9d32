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

const char* listener_name(std::size_t listener) noexcept {
  switch (listener) {
    case kListenerHttp: return "http";
    case kListenerTcp: return "tcp";
    case kListenerRobots: return "robots";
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
  auto per_listener = [&](const char* name, const char* type, const char* help, const PerListener& v) {
    o << "# HELP " << name << ' ' << help << "\n# TYPE " << name << ' ' << type << '\n';
    for (std::size_t i = 0; i < kListeners; ++i) {
      o << name << "{listener=\"" << listener_name(i) << "\"} " << v[i] << '\n';
    }
  };
  per_listener("icart_connections", "gauge", "Open connections, by listener.", conn_open);
  per_listener("icart_connections_accepted_total", "counter", "Connections accepted, by listener.",
               conn_accepted);
  per_listener("icart_connections_evicted_total", "counter",
               "Waiting connections closed at the cap to make room for a newcomer.", conn_evicted);
  o << "# HELP icart_connections_refused_total Connections refused at accept, by listener and reason.\n"
       "# TYPE icart_connections_refused_total counter\n";
  for (std::size_t i = 0; i < kListeners; ++i) {
    o << "icart_connections_refused_total{listener=\"" << listener_name(i) << "\",reason=\"per_address\"} "
      << conn_refused_address[i] << '\n'
      << "icart_connections_refused_total{listener=\"" << listener_name(i) << "\",reason=\"full\"} "
      << conn_refused_full[i] << '\n';
  }
  counter("icart_http_reserve_refused_total",
          "Requests refused while the HTTP listener was in its reserve (not /healthz, no valid token).",
          reserve_refused);
  o << "# HELP icart_sse_refused_total Event streams refused, by limit.\n"
       "# TYPE icart_sse_refused_total counter\n"
    << "icart_sse_refused_total{limit=\"total\"} " << sse_refused_total << '\n'
    << "icart_sse_refused_total{limit=\"per_token\"} " << sse_refused_token << '\n';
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
