// Plans a full park job (two approaches, the transport, two returns) into each of N random
// free slots of garages/large.json with three planners on the same queries:
//   ours                 the roadmap planner as the server uses it (PlannerOptions{})
//   reference            exhaustive A* on a fine lattice (0.25 m, 32 headings), shortcut
//   baseline_rrtconnect  OMPL RRTConnect with its default range and checking resolution
//   rrtconnect_tuned     OMPL RRTConnect, range 2 m, 0.05 m checks, shortcut (extra)
// and prints one JSON object: success_rate, median_ms, p95_ms, length_ratio (median over
// jobs of our length / reference length) for ours, and the same under baseline_rrtconnect.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <iostream>
#include <random>

#include <time.h>

#include "icart/layout/layout.hpp"
#include "icart/planner/planner.hpp"

using namespace icart;
using Clock = std::chrono::steady_clock;

namespace {

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto i = static_cast<std::size_t>(pos);
  const double f = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

double cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

struct Run {
  std::vector<bool> ok;
  std::vector<double> ms, cpu, length;
  std::vector<std::string> failures;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Planner benchmark (docs/planner.md)"};
  const char* src = std::getenv("ICART_SOURCE_DIR");
  std::string garage = std::string(src ? src : ".") + "/garages/large.json";
  int n = 200;
  unsigned seed = 7;
  double occupancy = 0.7;
  bool skip_baseline = false, skip_reference = false;
  std::string kind = "park";
  app.add_option("--garage", garage, "garage file");
  app.add_option("--jobs", n, "number of park jobs");
  app.add_option("--seed", seed, "random seed");
  app.add_option("--occupancy", occupancy, "fraction of the other slots holding a car");
  app.add_flag("--skip-baseline", skip_baseline, "leave out OMPL RRTConnect");
  app.add_option("--kind", kind, "park (the issue's benchmark), retrieve, or mixed")->check(CLI::IsMember({"park", "retrieve", "mixed"}));
  app.add_flag("--skip-reference", skip_reference, "leave out the reference (no length ratios; for profiling)");
  CLI11_PARSE(app, argc, argv);

  const layout::Layout L = layout::load_layout(garage);
  std::vector<std::pair<std::string, planner::PlannerOptions>> configs;
  configs.push_back({"ours", {}});
  planner::PlannerOptions ref;
  ref.method = planner::Method::Reference;
  if (!skip_reference) configs.push_back({"reference", ref});
  if (!skip_baseline) {
    planner::PlannerOptions rrt;
    rrt.method = planner::Method::RrtConnectDefault;
    configs.push_back({"baseline_rrtconnect", rrt});
    planner::PlannerOptions tuned;
    tuned.method = planner::Method::RrtConnect;
    configs.push_back({"rrtconnect_tuned", tuned});
  }
  std::vector<std::unique_ptr<planner::Planner>> planners;
  nlohmann::json build;
  for (const auto& [name, o] : configs) {
    const auto t = Clock::now();
    planners.push_back(std::make_unique<planner::Planner>(L, o));
    build[name] = std::chrono::duration<double, std::milli>(Clock::now() - t).count();
  }
  std::vector<const layout::Bay*> entries, exits;
  for (const auto& b : L.bays) {
    if (b.kind != layout::Bay::Kind::Exit) entries.push_back(&b);
    if (b.kind != layout::Bay::Kind::Entry) exits.push_back(&b);
  }

  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<Run> runs(configs.size());
  for (int q = 0; q < n; ++q) {
    // A fresh random garage state; the target slot is free.
    const std::size_t target = std::uniform_int_distribution<std::size_t>(0, L.slots.size() - 1)(rng);
    std::vector<bool> full(L.slots.size());
    for (std::size_t s = 0; s < L.slots.size(); ++s) full[s] = s != target && u(rng) < occupancy;
    const auto& pair = L.pairs[static_cast<std::size_t>(q) % L.pairs.size()];
    const bool park = kind == "park" || (kind == "mixed" && q % 2 == 0);
    const auto& bays = park ? entries : exits;
    const auto* bay = bays[std::uniform_int_distribution<std::size_t>(0, bays.size() - 1)(rng)];
    if (!park) full[target] = true;
    for (std::size_t c = 0; c < configs.size(); ++c) {
      auto& P = *planners[c];
      for (std::size_t s = 0; s < L.slots.size(); ++s) {
        if (full[s]) P.park_car(L.slots[s].id, L.max_car);
        else P.remove_car(L.slots[s].id);
      }
      planner::JobRequest req;
      req.job_id = "job" + std::to_string(q);
      req.kind = park ? planner::JobKind::Park : planner::JobKind::Retrieve;
      req.slot_id = L.slots[target].id;
      req.bay_id = bay->id;
      req.car = L.max_car;
      for (int i = 0; i < 2; ++i) {
        const auto home = L.home_of(pair.robots[i]);
        req.robots[static_cast<std::size_t>(i)] = {pair.robots[i], home, home};
      }
      for (const auto& other : L.pairs)
        if (other.id != pair.id)
          for (const auto& rid : other.robots) req.standing_robots.push_back(L.home_of(rid));
      const double budget_s = c == 0 ? 2.0 : 30.0;
      req.deadline = Clock::now() + std::chrono::milliseconds(static_cast<long>(budget_s * 1000));
      planner::ReservationTable table;
      const auto t0 = Clock::now();
      const double c0 = cpu_ms();
      const auto plan = P.plan_job(req, table);
      const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      runs[c].cpu.push_back(cpu_ms() - c0);
      double len = 0;
      for (const auto& s : plan.segments) len += s.length_m;
      runs[c].ok.push_back(plan.found());
      runs[c].ms.push_back(ms);
      runs[c].length.push_back(plan.found() ? len : 0);
      if (!plan.found() && runs[c].failures.size() < 5)
        runs[c].failures.push_back(req.slot_id + ": " + planner::to_string(plan.status) + ": " + plan.message);
    }
  }
  auto summary = [&](std::size_t c) {
    nlohmann::json j;
    const auto& r = runs[c];
    std::vector<double> ratios;
    int ok = 0;
    for (int q = 0; q < n; ++q) {
      const auto uq = static_cast<std::size_t>(q);
      ok += r.ok[uq];
      if (!skip_reference && r.ok[uq] && runs[1].ok[uq] && runs[1].length[uq] > 0)
        ratios.push_back(r.length[uq] / runs[1].length[uq]);
    }
    j["success_rate"] = static_cast<double>(ok) / n;
    j["median_ms"] = quantile(r.ms, 0.5);
    j["p95_ms"] = quantile(r.ms, 0.95);
    j["max_ms"] = quantile(r.ms, 1.0);
    // CPU time of the planning thread: the same figures without the other processes'
    // share of this 2-core machine.
    j["median_cpu_ms"] = quantile(r.cpu, 0.5);
    j["p95_cpu_ms"] = quantile(r.cpu, 0.95);
    j["length_ratio"] = quantile(ratios, 0.5);
    j["length_ratio_p95"] = quantile(ratios, 0.95);
    j["length_ratio_min"] = quantile(ratios, 0.0);
    j["roadmap_build_ms"] = build[configs[c].first];
    if (!r.failures.empty()) j["first_failures"] = r.failures;
    return j;
  };
  nlohmann::json out = summary(0);
  out["garage"] = L.name;
  out["jobs"] = n;
  out["occupancy"] = occupancy;
  out["kind"] = kind;
  if (!skip_reference) {
    out["reference"] = summary(1);
    out["reference"].erase("length_ratio");
    out["reference"].erase("length_ratio_p95");
    out["reference"].erase("length_ratio_min");
    out["reference"]["method"] = "A* on a 0.25 m x 32-heading lattice, unweighted, exact checks, shortcut";
  }
  if (!skip_baseline) {
    out["baseline_rrtconnect"] = summary(skip_reference ? 1 : 2);
    // Not asked for: OMPL RRTConnect with our range, resolution and shortcutting, to show
    // what the roadmap adds over a well-configured sampling planner.
    out["rrtconnect_tuned"] = summary(skip_reference ? 2 : 3);
  }
  std::cout << out.dump(2) << std::endl;
  return 0;
}
