// icart-plan: plans one park or retrieve job in a garage file, prints a JSON summary per
// segment and writes an SVG of the garage with the paths and the footprints along them.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <iostream>
#include <random>
#include <set>
#include <sstream>

#include "icart/layout/layout.hpp"
#include "icart/planner/planner.hpp"

using namespace icart;
using layout::Box;
using layout::Pose2;

namespace {

std::string polygon(const Box& b, const char* style) {
  std::ostringstream os;
  os << "<polygon points=\"";
  for (const auto& c : layout::corners(b)) os << c.x << ',' << c.y << ' ';
  os << "\" style=\"" << style << "\"/>\n";
  return os.str();
}

void footprints_along(std::ostringstream& svg, const layout::Trajectory& tr, const std::vector<Box>& fp,
                      const char* style, double every_m) {
  double since = every_m;
  for (std::size_t k = 0; k < tr.samples.size(); ++k) {
    const auto& s = tr.samples[k];
    if (k) since += std::hypot(s.x - tr.samples[k - 1].x, s.y - tr.samples[k - 1].y) + 0.5 * std::abs(s.theta - tr.samples[k - 1].theta);
    if (since < every_m && k + 1 != tr.samples.size()) continue;
    since = 0;
    for (const auto& b : fp) svg << polygon(Box{layout::compose({s.x, s.y, s.theta}, b.pose), b.length, b.width}, style);
  }
}

void path_line(std::ostringstream& svg, const std::vector<Pose2>& p, const char* colour) {
  svg << "<polyline fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"0.15\" points=\"";
  for (const auto& q : p) svg << q.x << ',' << q.y << ' ';
  svg << "\"/>\n";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Plan a park or retrieve job and summarise it (docs/planner.md)"};
  std::string garage, park_slot, retrieve_slot, bay_id, pair_id, svg_path = "plan.svg";
  double occupancy = 0.6, deadline_ms = 2000;
  unsigned seed = 1;
  app.add_option("--garage", garage, "garage layout file (JSON)")->required();
  auto* p = app.add_option("--park", park_slot, "park a car from the entry bay into this slot");
  auto* r = app.add_option("--retrieve", retrieve_slot, "retrieve the car in this slot to the exit bay");
  p->excludes(r);
  app.add_option("--bay", bay_id, "bay to use (default: the first that fits the job)");
  app.add_option("--pair", pair_id, "robot pair (default: the first)");
  app.add_option("--occupancy", occupancy, "fraction of the other slots holding a car (random)")->check(CLI::Range(0.0, 1.0));
  app.add_option("--seed", seed, "seed for the parked cars");
  app.add_option("--deadline-ms", deadline_ms, "planning deadline")->check(CLI::PositiveNumber);
  app.add_option("--svg", svg_path, "SVG output file");
  CLI11_PARSE(app, argc, argv);
  if (park_slot.empty() == retrieve_slot.empty()) {
    std::cerr << "icart-plan: give exactly one of --park SLOT or --retrieve SLOT\n";
    return 2;
  }
  layout::Layout L;
  try {
    L = layout::load_layout(garage);
  } catch (const layout::LayoutError& e) {
    std::cerr << e.what() << '\n';
    return 2;
  }
  const bool park = !park_slot.empty();
  const std::string slot_id = park ? park_slot : retrieve_slot;
  if (!L.find_slot(slot_id)) {
    std::cerr << "icart-plan: no slot '" << slot_id << "' in " << garage << '\n';
    return 2;
  }
  const layout::RobotPair* pair = L.pairs.empty() ? nullptr : &L.pairs.front();
  for (const auto& pp : L.pairs)
    if (pp.id == pair_id) pair = &pp;
  if (!pair || (!pair_id.empty() && pair->id != pair_id)) {
    std::cerr << "icart-plan: no pair '" << pair_id << "'\n";
    return 2;
  }
  const layout::Bay* bay = nullptr;
  for (const auto& b : L.bays)
    if ((bay_id.empty() || b.id == bay_id) && (park ? b.kind != layout::Bay::Kind::Exit : b.kind != layout::Bay::Kind::Entry)) {
      bay = &b;
      break;
    }
  if (!bay) {
    std::cerr << "icart-plan: no suitable bay '" << bay_id << "'\n";
    return 2;
  }

  const auto t_build = std::chrono::steady_clock::now();
  planner::Planner planner(L);
  const double build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_build).count();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  for (const auto& s : L.slots)
    if ((s.id != slot_id && u(rng) < occupancy) || (!park && s.id == slot_id)) planner.park_car(s.id, L.max_car);

  planner::JobRequest req;
  req.job_id = "icart-plan";
  req.kind = park ? planner::JobKind::Park : planner::JobKind::Retrieve;
  req.slot_id = slot_id;
  req.bay_id = bay->id;
  req.car = L.max_car;
  for (int i = 0; i < 2; ++i) {
    const Pose2 home = L.home_of(pair->robots[i]);
    req.robots[static_cast<std::size_t>(i)] = {pair->robots[i], home, home};
  }
  for (const auto& other : L.pairs)
    if (other.id != pair->id)
      for (const auto& rid : other.robots) req.standing_robots.push_back(L.home_of(rid));
  req.deadline = std::chrono::steady_clock::now() + std::chrono::microseconds(static_cast<long>(deadline_ms * 1000));
  planner::ReservationTable reservations;
  const planner::JobPlan plan = planner.plan_job(req, reservations);

  nlohmann::json out;
  out["garage"] = L.name;
  out["job"] = park ? "park" : "retrieve";
  out["slot"] = slot_id;
  out["bay"] = bay->id;
  out["pair"] = pair->id;
  out["status"] = planner::to_string(plan.status);
  if (!plan.found()) {
    out["failed_part"] = planner::to_string(plan.failed_part);
    out["failed_robot"] = plan.failed_robot;
    out["message"] = plan.message;
  }
  out["roadmap_build_ms"] = build_ms;
  out["planning_ms"] = plan.planning_ms;
  out["collision_checks"] = plan.collision_checks;
  auto& segs = out["segments"] = nlohmann::json::array();
  double total_len = 0, total_dur = 0;
  for (const auto& s : plan.segments) {
    segs.push_back({{"part", planner::to_string(s.part)}, {"robot", s.robot_id}, {"length_m", s.length_m},
                    {"duration_s", s.duration_s}, {"wait_s", s.wait_s}, {"planning_ms", s.planning_ms},
                    {"collision_checks", s.collision_checks}, {"method", s.method}});
    total_len += s.length_m;
  }
  if (plan.found()) total_dur = plan.robots[0].ret.end_time() - req.start_time;
  out["total_length_m"] = total_len;
  out["job_duration_s"] = total_dur;

  // SVG, y up.
  std::ostringstream svg;
  const double W = L.outline_max.x - L.outline_min.x + 2, H = L.outline_max.y - L.outline_min.y + 2;
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"" << L.outline_min.x - 1 << ' ' << L.outline_min.y - 1 << ' ' << W << ' ' << H
      << "\" width=\"" << W * 12 << "\" height=\"" << H * 12 << "\">\n<g transform=\"translate(0," << (L.outline_min.y + L.outline_max.y)
      << ") scale(1,-1)\">\n<rect x=\"" << L.outline_min.x - 1 << "\" y=\"" << L.outline_min.y - 1 << "\" width=\"" << W << "\" height=\"" << H
      << "\" fill=\"white\"/>\n";
  for (const auto& b : L.static_obstacles()) svg << polygon(b, "fill:#444");
  for (const auto& b : L.no_go) svg << polygon(b, "fill:#f4c7c3;stroke:#c33;stroke-width:0.05");
  for (const auto& s : L.slots) {
    svg << polygon(Box{s.pose, s.length, s.width}, s.id == slot_id ? "fill:none;stroke:#06c;stroke-width:0.12" : "fill:none;stroke:#bbb;stroke-width:0.04");
    if (auto c = planner.car_in(s.id)) svg << polygon(layout::car_box(*c, s.pose), "fill:#ccc");
  }
  for (const auto& b : L.bays) svg << polygon(Box{b.pose, b.length, b.width}, "fill:#e0f0e0;stroke:#393;stroke-width:0.08");
  for (const auto& h : L.homes) svg << polygon(layout::robot_box(L.robot, h.pose), "fill:none;stroke:#999;stroke-dasharray:0.2;stroke-width:0.05");
  for (const auto& rp : req.standing_robots) svg << polygon(layout::robot_box(L.robot, rp), "fill:#fd8");
  if (plan.found()) {
    const std::vector<Box> rfp{Box{{0, 0, 0}, L.robot.length, L.robot.width}};
    const auto parts = layout::assembly_parts(L.robot, req.car, {0, 0, 0});
    const std::vector<Box> afp(parts.begin(), parts.end());
    const char* colours[2] = {"#d40", "#08a"};
    footprints_along(svg, plan.transport, afp, "fill:none;stroke:#6a3;stroke-width:0.04", 3.0);
    path_line(svg, plan.transport_path, "#6a3");
    for (int i = 0; i < 2; ++i) {
      const auto& rp = plan.robots[static_cast<std::size_t>(i)];
      std::string st = std::string("fill:none;stroke:") + colours[i] + ";stroke-width:0.03";
      footprints_along(svg, rp.approach, rfp, st.c_str(), 2.0);
      footprints_along(svg, rp.ret, rfp, (st + ";stroke-dasharray:0.15").c_str(), 2.0);
      path_line(svg, rp.approach_path, colours[i]);
      path_line(svg, rp.return_path, colours[i]);
    }
  }
  svg << "</g>\n</svg>\n";
  std::ofstream f(svg_path);
  f << svg.str();
  out["svg"] = svg_path;
  std::cout << out.dump(2) << std::endl;
  return plan.found() ? 0 : 1;
}
