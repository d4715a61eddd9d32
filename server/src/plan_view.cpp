#include "plan_view.hpp"

#include <nlohmann/json.hpp>

#include <cmath>

namespace icart::server {
using nlohmann::json;

namespace {
json pose_json(const api::Pose2& p) { return json{{"x", p.x}, {"y", p.y}, {"theta", p.theta}}; }

double mm(double v) { return std::round(v * 1000.0) / 1000.0; }

/// [[x, y, theta], ...], at most kMaxPlanPoints, first and last kept.
json points(const std::vector<api::robot::Sample>& s) {
  json out = json::array();
  if (s.empty()) return out;
  const std::size_t step = (s.size() + kMaxPlanPoints - 2) / (kMaxPlanPoints - 1);
  for (std::size_t i = 0; i < s.size(); i += std::max<std::size_t>(step, 1)) {
    out.push_back(json::array({mm(s[i].x), mm(s[i].y), mm(s[i].theta)}));
  }
  if ((s.size() - 1) % std::max<std::size_t>(step, 1) != 0) {
    out.push_back(json::array({mm(s.back().x), mm(s.back().y), mm(s.back().theta)}));
  }
  return out;
}
}  // namespace

std::string plan_json(const api::JobView& job, const PlanOutput& p) {
  json paths = json::array();
  auto add = [&](const char* step, const std::string& robot, const std::vector<api::robot::Sample>& s) {
    if (s.empty()) return;
    const double t0 = s.front().t, t1 = s.back().t;
    paths.push_back(json{{"step", step}, {"robot", robot}, {"start_s", t0}, {"end_s", t1}, {"points", points(s)}});
  };
  add("approach", job.leader, p.leader_approach);
  add("approach", job.follower, p.follower_approach);
  add("dock", job.leader, p.leader_dock);
  add("dock", job.follower, p.follower_dock);
  add("transport", "car", p.transport);
  add("return", job.leader, p.leader_return);
  add("return", job.follower, p.follower_return);
  return json{{"job_id", job.id},
              {"leader", job.leader},
              {"follower", job.follower},
              {"leader_dock_offset", pose_json(p.leader_dock_offset)},
              {"follower_dock_offset", pose_json(p.follower_dock_offset)},
              {"paths", std::move(paths)}}
      .dump();
}

}  // namespace icart::server
