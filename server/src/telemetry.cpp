#include "telemetry.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>

namespace icart::server {
using nlohmann::json;

namespace {
double wrap(double a) {
  a = std::remainder(a, 2.0 * M_PI);
  return a <= -M_PI ? a + 2.0 * M_PI : a;
}
}  // namespace

std::vector<ErrorSample> estimation_error(const std::vector<db::TelemetryRow>& leader,
                                          const std::vector<db::TelemetryRow>& follower,
                                          double max_gap_s) {
  std::vector<ErrorSample> out;
  if (leader.empty()) return out;
  out.reserve(follower.size());
  for (const auto& f : follower) {
    const auto it = std::lower_bound(leader.begin(), leader.end(), f.clock_s,
                                     [](const db::TelemetryRow& r, double t) { return r.clock_s < t; });
    if (it == leader.end()) break;
    double rx = 0, ry = 0, rt = 0;
    if (it->clock_s == f.clock_s) {
      rx = it->x, ry = it->y, rt = it->theta;
    } else {
      if (it == leader.begin()) continue;
      const auto& b = *it;
      const auto& a = *(it - 1);
      if (b.clock_s - a.clock_s > max_gap_s) continue;
      const double u = (f.clock_s - a.clock_s) / (b.clock_s - a.clock_s);
      rx = a.x + u * (b.x - a.x);
      ry = a.y + u * (b.y - a.y);
      rt = a.theta + u * wrap(b.theta - a.theta);
    }
    out.push_back(ErrorSample{f.clock_s, f.x - rx, f.y - ry, wrap(f.theta - rt)});
  }
  return out;
}

std::string telemetry_json(std::int64_t job_id, const std::vector<db::TelemetryRow>& rows) {
  std::vector<db::TelemetryRow> leader, follower;
  for (const auto& r : rows) (r.role == "leader" ? leader : follower).push_back(r);
  auto by_clock = [](const db::TelemetryRow& a, const db::TelemetryRow& b) { return a.clock_s < b.clock_s; };
  std::stable_sort(leader.begin(), leader.end(), by_clock);
  std::stable_sort(follower.begin(), follower.end(), by_clock);
  auto side = [](const std::vector<db::TelemetryRow>& v) {
    if (v.empty()) return json(nullptr);
    json s = json::array();
    for (const auto& r : v) s.push_back(json::array({r.clock_s, r.fx, r.fy, r.mz, r.x, r.y, r.theta}));
    return json{{"robot", v.front().robot}, {"samples", std::move(s)}};
  };
  json err = json::array();
  for (const auto& e : estimation_error(leader, follower)) {
    err.push_back(json::array({e.clock_s, e.ex, e.ey, e.etheta}));
  }
  return json{{"job_id", job_id},
              {"columns", {"clock_s", "fx", "fy", "mz", "x", "y", "theta"}},
              {"leader", side(leader)},
              {"follower", side(follower)},
              {"error_columns", {"clock_s", "ex", "ey", "etheta"}},
              {"error", std::move(err)},
              {"max_samples_per_robot", kMaxTelemetryPerRobot}}
      .dump();
}

}  // namespace icart::server
