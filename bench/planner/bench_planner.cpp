// Plans a full park job (two approaches, the transport, two returns) into each of N random
// free slots of garages/large.json with three planners on the same queries:
//   ours                 the roadmap planner as the server uses it (PlannerOptions{})
//   reference            exhaustive A* on a fine lattice (0.25 m, 32 headings), shortcut
//   baseline_rrtconnect  OMPL RRTConnect with its default range and checking resolution
//   rrtconnect_tuned     OMPL RRTConnect, range 2 m, 0.05 m checks, shortcut (extra)
// and prints one JSON object: success_rate, median_ms, p95_ms, length_ratio (median over
// jobs of our length / reference length) for ours, and the same under baseline_rrtconnect.
// Under with_reservations (--busy-jobs, 0 to leave out): a sequence of parks and retrieves,
// one pair after the other, each planned against the committed reservations of every other
// pair's job still running, with the default time clearance (2 s) and with none ("flush"):
// planning time, how many found plans commit refused, and how many would meet another job
// moved by up to 2 s either way (fragile).
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <iostream>
#include <optional>
#include <map>
#include <random>
#include <regex>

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

// A failure message without its ids, so that failures of one kind count together:
// "robot R5's approach: blocked by reserved motion 'R1 return' of job busy6" ->
// "approach: blocked by reserved motion 'return'".
std::string failure_kind(const std::string& msg) {
  static const std::regex robot("robot R[0-9]+'s "), label("'R[0-9]+ "), job(" of job [^ ]+"), slot("(slot|bay) [A-Z]+[0-9]+");
  std::string k = std::regex_replace(msg, robot, "");
  k = std::regex_replace(k, label, "'");
  k = std::regex_replace(k, job, "");
  return std::regex_replace(k, slot, "$1");
}

struct Run {
  std::vector<bool> ok;
  std::vector<double> ms, cpu, length;
  std::vector<std::string> failures;
};

// Parks (even jobs, entry bays in turn) and retrieves (odd, to an exit bay no running
// retrieve delivers to; else a park), pair after pair, job q starting from the pair's homes
// at q * gap on the reservation clock, or once the pair's previous job has brought it home.
// Before job q that previous job is released (done), so every other pair's job is running
// and reserved. The garage state carries over: a park's slot holds its car from the commit
// on, a retrieve's slot is emptied when its job is released. (Cars waiting in entry bays are
// not modelled: the server adds those as obstacles.)
nlohmann::json busy_sequence(const layout::Layout& L, unsigned seed, double occupancy, int jobs, double gap,
                             double clearance, bool in_time_order) {
  planner::PlannerOptions o;
  o.time_clearance = clearance;
  planner::Planner P(L, o);
  std::mt19937 rng(seed + 1);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<bool> full(L.slots.size()), busy_slot(L.slots.size());
  for (std::size_t s = 0; s < L.slots.size(); ++s)
    if ((full[s] = u(rng) < occupancy)) P.park_car(L.slots[s].id, L.max_car);
  std::vector<const layout::Bay*> entries, exits;
  for (const auto& b : L.bays) (b.kind == layout::Bay::Kind::Exit ? exits : entries).push_back(&b);
  planner::ReservationTable table;
  struct Running {
    std::string id;
    std::size_t slot;
    bool park;
    std::string bay;
    std::vector<planner::Reservation> reservations;
  };
  std::vector<std::optional<Running>> running(L.pairs.size());
  std::vector<double> home_at(L.pairs.size(), 0.0);  // when each pair is home after its last job
  std::vector<double> ms, ms_found, ms_failed;
  int found = 0, refused = 0, fragile = 0, planned = 0;
  double wait = 0;
  std::vector<std::string> failures;
  std::map<std::string, int> kinds;
  const bool trace = std::getenv("ICART_BENCH_TRACE") != nullptr;  // one line per job on stderr
  for (int q = 0; q < jobs; ++q) {
    // Round robin: pair q mod n, each from when it is home again (a pair whose job failed
    // starts its next one at q * gap, maybe long before the jobs planned meanwhile: the
    // sequence plans out of time order). In time order, as the server plans (a job for a
    // free pair, at the time it is planned): the pair home first takes the job.
    std::size_t pi = static_cast<std::size_t>(q) % L.pairs.size();
    if (in_time_order)
      pi = static_cast<std::size_t>(std::min_element(home_at.begin(), home_at.end()) - home_at.begin());
    double free_from = home_at[pi];  // the pair is home again
    if (auto& r = running[pi]) {
      table.release(r->id);
      if (!r->park) {
        P.remove_car(L.slots[r->slot].id);
        full[r->slot] = false;
      }
      busy_slot[r->slot] = false;
      r.reset();
    }
    // A retrieve needs an exit bay no running retrieve delivers to (the server queues it
    // until then): else this job is a park.
    const layout::Bay* exit_bay = nullptr;
    for (std::size_t k = 0; k < exits.size() && !exit_bay; ++k) {
      const auto* b = exits[(static_cast<std::size_t>(q / 2) + k) % exits.size()];
      bool taken = false;
      for (const auto& r : running) taken = taken || (r && !r->park && r->bay == b->id);
      if (!taken) exit_bay = b;
    }
    const bool park = q % 2 == 0 || !exit_bay;
    std::vector<std::size_t> candidates;
    for (std::size_t s = 0; s < L.slots.size(); ++s)
      if (!busy_slot[s] && full[s] != park) candidates.push_back(s);
    if (candidates.empty()) continue;
    const std::size_t target = candidates[std::uniform_int_distribution<std::size_t>(0, candidates.size() - 1)(rng)];
    planner::JobRequest req;
    req.job_id = "busy" + std::to_string(q);
    req.kind = park ? planner::JobKind::Park : planner::JobKind::Retrieve;
    req.slot_id = L.slots[target].id;
    req.bay_id = park ? entries[static_cast<std::size_t>(q / 2) % entries.size()]->id : exit_bay->id;
    req.car = L.max_car;
    req.start_time = std::max(q * gap, free_from);
    const auto& pair = L.pairs[pi];
    for (int i = 0; i < 2; ++i) {
      const auto home = L.home_of(pair.robots[i]);
      req.robots[static_cast<std::size_t>(i)] = {pair.robots[i], home, home};
    }
    for (std::size_t k = 0; k < L.pairs.size(); ++k)  // idle pairs stand at home
      if (k != pi && !running[k])
        for (const auto& rid : L.pairs[k].robots) req.standing_robots.push_back(L.home_of(rid));
    req.deadline = Clock::now() + std::chrono::seconds(10);  // the server's default limit
    ++planned;
    const auto t0 = Clock::now();
    const auto plan = P.plan_job(req, table);
    ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    (plan.found() ? ms_found : ms_failed).push_back(ms.back());
    if (!plan.found()) {
      if (trace) std::cerr << req.job_id << " " << req.slot_id << " start " << req.start_time << ": " << plan.message << "\n";
      if (failures.size() < 5)
        failures.push_back(req.job_id + " " + req.slot_id + ": " + planner::to_string(plan.status) + ": " + plan.message);
      ++kinds[std::string(planner::to_string(plan.status)) + ": " + failure_kind(plan.message)];
      continue;
    }
    ++found;
    for (const auto& sg : plan.segments) wait += sg.wait_s;
    if (trace) {
      std::cerr << req.job_id << " " << req.slot_id << " start " << req.start_time << ":";
      for (const auto& sg : plan.segments)
        std::cerr << " " << planner::to_string(sg.part) << (sg.robot_id.empty() ? "" : " " + sg.robot_id) << " wait "
                  << sg.wait_s << " dur " << sg.duration_s << ";";
      std::cerr << " ends " << plan.robots[0].ret.end_time() << "/" << plan.robots[1].ret.end_time() << "\n";
    }
    // Would it meet a running job that is up to 2 s late or early?
    bool meets = false;
    for (double sh = -2.0; sh <= 2.0 + 1e-9 && !meets; sh += 0.5) {
      if (std::abs(sh) < 1e-9) continue;
      planner::ReservationTable moved(table.check_dt(), table.margin());
      for (const auto& r : running) {
        if (!r) continue;
        auto m = r->reservations;
        for (auto& x : m) {
          x.trajectory = layout::shifted(x.trajectory, sh);
          if (std::isfinite(x.hold_until)) x.hold_until += sh;
        }
        (void)moved.commit(m);
      }
      meets = moved.commit(plan.reservations).has_value();
    }
    fragile += meets;
    if (table.commit(plan.reservations)) {
      ++refused;
      continue;
    }
    if (park) {
      P.park_car(req.slot_id, L.max_car);
      full[target] = true;
    }
    busy_slot[target] = true;
    running[pi] = Running{req.job_id, target, park, req.bay_id, plan.reservations};
    for (const auto& x : plan.reservations) home_at[pi] = std::max(home_at[pi], x.trajectory.end_time());
  }
  nlohmann::json j;
  j["time_clearance_s"] = clearance;
  j["order"] = in_time_order ? "time (the pair home first takes the job)" : "round robin";
  j["planned"] = planned;
  j["success_rate"] = planned ? static_cast<double>(found) / planned : 0.0;
  j["commit_refused"] = refused;
  j["fragile_within_2s"] = fragile;
  j["mean_wait_s"] = found ? wait / found : 0.0;
  j["median_ms"] = quantile(ms, 0.5);
  j["p95_ms"] = quantile(ms, 0.95);
  j["max_ms"] = quantile(ms, 1.0);
  j["found_median_ms"] = quantile(ms_found, 0.5);
  j["found_p95_ms"] = quantile(ms_found, 0.95);
  j["failed_median_ms"] = quantile(ms_failed, 0.5);
  if (!failures.empty()) j["first_failures"] = failures;
  if (!kinds.empty()) j["failure_kinds"] = kinds;
  return j;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Planner benchmark (docs/planner.md)"};
  const char* src = std::getenv("ICART_SOURCE_DIR");
  std::string garage = std::string(src ? src : ".") + "/garages/large.json";
  int n = 200;
  unsigned seed = 7;
  double occupancy = 0.7;
  bool skip_baseline = false, skip_reference = false;
  int busy_jobs = 60;
  double busy_gap = 15.0;
  std::string kind = "park";
  app.add_option("--garage", garage, "garage file");
  app.add_option("--jobs", n, "number of park jobs");
  app.add_option("--seed", seed, "random seed");
  app.add_option("--occupancy", occupancy, "fraction of the other slots holding a car");
  app.add_flag("--skip-baseline", skip_baseline, "leave out OMPL RRTConnect");
  app.add_option("--kind", kind, "park (the issue's benchmark), retrieve, or mixed")->check(CLI::IsMember({"park", "retrieve", "mixed"}));
  app.add_flag("--skip-reference", skip_reference, "leave out the reference (no length ratios; for profiling)");
  app.add_option("--busy-jobs", busy_jobs, "jobs of the sequence planned against other pairs' reservations (0: none)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--busy-gap", busy_gap, "s between the start times of consecutive jobs of that sequence")
      ->check(CLI::PositiveNumber);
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
  if (busy_jobs > 0) {
    nlohmann::json busy;
    busy["jobs"] = busy_jobs;
    busy["gap_s"] = busy_gap;
    busy["jobs_running_at_once"] = L.pairs.size();
    for (const double clearance : {planner::PlannerOptions{}.time_clearance, 0.0})
      busy[clearance > 0 ? "clearance" : "flush"] = busy_sequence(L, seed, occupancy, busy_jobs, busy_gap, clearance, false);
    busy["clearance_in_time_order"] =
        busy_sequence(L, seed, occupancy, busy_jobs, busy_gap, planner::PlannerOptions{}.time_clearance, true);
    out["with_reservations"] = busy;
  }
  std::cout << out.dump(2) << std::endl;
  return 0;
}
