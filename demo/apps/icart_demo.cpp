// icart-demo: the whole garage, end to end, from one command.
//
// Brings up icart-server, icart-sim --garage (lockstep) and one icart-agent
// per robot through icart::launch, then plays a morning at the garage:
// cars are driven into the entry bays (the simulator's control channel) and
// parked, and later fetched to the exit bays, every job submitted through
// the REST API like a ticket machine would. A car is driven in only when its
// bay is clear, and a delivered car is driven away (removed from the
// simulator) once the robots have set it down. While the jobs run it prints
// every state change and rewrites an SVG map of the garage; at the end a
// summary (simulated time): jobs done and failed, cars per hour, mean job
// time, and the collisions the simulator's own monitor recorded.
#include "icart/launch/garage.hpp"
#include "icart/layout/layout.hpp"
#include "svg.hpp"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <sstream>
#include <thread>

namespace fs = std::filesystem;
using nlohmann::json;
using namespace std::chrono_literals;
namespace launch = icart::launch;

namespace {

std::atomic<bool> g_interrupted{false};
extern "C" void on_signal(int) { g_interrupted.store(true); }

struct CarClass {
  double length, width, mass_kg;
};
/// The demo's cars (docs/garage-format.md's classes of car).
constexpr std::array<CarClass, 3> kCarMix{{{4.7, 1.8, 1500.0}, {3.4, 1.48, 800.0}, {5.0, 1.9, 2300.0}}};

struct Car {
  std::string plate;
  double length = 4.5, width = 1.8, mass_kg = 1500;
  std::string entry, exit;
  // The two jobs and what the demo saw of them (simulated seconds).
  std::int64_t park_id = 0, retrieve_id = 0;
  std::string park_state, retrieve_state;
  double park_submit_t = -1, park_end_t = -1, retrieve_submit_t = -1, retrieve_end_t = -1;
  bool in_sim = false;       // the simulator has this car
  bool removed = false;      // driven away from the exit bay
  std::string slot;
  double placement_m = -1;   // its centre from its slot's once parked (the simulator's pose)
};

// v with `prec` decimals in at least `width` characters.
std::string fmt(int width, int prec, double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%*.*f", width, prec, v);
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"icart-demo: park and retrieve a sequence of cars in a simulated garage, end to end"};
  std::string garage = "garages/demo.json", out_dir = "out/demo", bin_dir, pairs_csv;
  int cars_n = 6;
  double svg_every = 2.0, timeout_s = 1500;
  bool as_json = false, stay = false;
  app.add_option("--garage", garage, "Garage file")->capture_default_str();
  app.add_option("--cars", cars_n, "Cars to park and then retrieve (each gives two jobs)")->capture_default_str()->check(CLI::Range(1, 200));
  app.add_option("--pairs", pairs_csv, "Robot pairs to run, comma-separated (default: every pair)");
  app.add_option("--out", out_dir, "Output folder: garage.svg (live map) and run/ (DB, logs)")->capture_default_str();
  app.add_option("--svg-every", svg_every, "Rewrite the SVG map this often [s wall]")->capture_default_str();
  app.add_option("--timeout", timeout_s, "Give up after this long [s wall]")->capture_default_str();
  app.add_option("--bin-dir", bin_dir, "Where icart-server, icart-sim, icart-agent are (default: beside icart-demo)");
  std::vector<std::string> server_extra, agent_extra;
  app.add_option("--agent-arg", agent_extra, "Extra option for every icart-agent (repeatable), e.g. --agent-arg=--spin-us=0");
  app.add_option("--server-arg", server_extra, "Extra option for icart-server (repeatable), e.g. --server-arg=--log-level=debug");
  app.add_flag("--json", as_json, "Print the summary as one JSON object (progress goes to stderr)");
  app.add_flag("--stay", stay, "Keep the garage running after the jobs until Ctrl-C (to look at the dashboard)");
  CLI11_PARSE(app, argc, argv);

  std::ostream& log = as_json ? std::cerr : std::cout;
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGPIPE, SIG_IGN);

  icart::layout::Layout L;
  try {
    L = icart::layout::load_layout(garage);
  } catch (const std::exception& e) {
    std::cerr << "icart-demo: " << e.what() << "\n";
    return 2;
  }
  std::vector<std::string> entries, exits;
  for (const auto& b : L.bays) {
    if (b.kind != icart::layout::Bay::Kind::Exit) entries.push_back(b.id);
    if (b.kind != icart::layout::Bay::Kind::Entry) exits.push_back(b.id);
  }

  fs::create_directories(out_dir);
  const std::string run_dir = (fs::path(out_dir) / "run").string();
  const std::string svg_path = (fs::path(out_dir) / "garage.svg").string();
  std::error_code ec;
  fs::remove_all(run_dir, ec);

  launch::GarageOptions o;
  o.garage_file = garage;
  o.run_dir = run_dir;
  o.bin_dir = bin_dir;
  o.server_args = {"--heartbeat-timeout-ms", "5000"};  // wall-clock heartbeats: tolerate a loaded machine
  o.server_args.insert(o.server_args.end(), server_extra.begin(), server_extra.end());
  o.agent_args = agent_extra;
  if (!pairs_csv.empty()) {
    std::stringstream ss(pairs_csv);
    for (std::string p; std::getline(ss, p, ',');)
      if (!p.empty()) o.pairs.push_back(p);
  }
  const auto wall0 = std::chrono::steady_clock::now();
  std::unique_ptr<launch::Garage> g;
  try {
    log << "icart-demo: starting icart-server, icart-sim (lockstep) and the agents of " << garage << " ...\n" << std::flush;
    g = std::make_unique<launch::Garage>(o);
  } catch (const std::exception& e) {
    std::cerr << "icart-demo: bring-up failed: " << e.what() << "\n";
    return 2;
  }
  std::string robots;
  for (const auto& r : g->robots()) robots += (robots.empty() ? "" : " ") + r;
  log << "icart-demo: up in " << fmt(0, 1, std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count())
      << " s: pairs";
  for (const auto& p : g->pairs()) log << " " << p;
  log << " (robots " << robots << "), all idle\n"
      << "  dashboard  " << g->dashboard_url() << "\n"
      << "  REST       http://127.0.0.1:" << g->http_port() << "/api/v1/jobs   (operator token in " << run_dir << "/token-operator.out)\n"
      << "  database   " << g->db_path() << "\n"
      << "  map        " << svg_path << " (rewritten every " << svg_every << " s)\n"
      << std::flush;

  std::vector<Car> cars(static_cast<std::size_t>(cars_n));
  std::map<std::string, icart::demo::CarSize> sizes;
  for (int i = 0; i < cars_n; ++i) {
    Car& c = cars[static_cast<std::size_t>(i)];
    char plate[32];
    std::snprintf(plate, sizeof plate, "DEMO-%02d", i + 1);
    c.plate = plate;
    // A mix of real cars, in turn: a sedan, a kei car and a large SUV.
    const CarClass& k = kCarMix[static_cast<std::size_t>(i) % kCarMix.size()];
    c.length = std::min(L.max_car.length, k.length);
    c.width = std::min(L.max_car.width, k.width);
    c.mass_kg = std::min(L.max_car.mass_kg, k.mass_kg);
    c.entry = entries[static_cast<std::size_t>(i) % entries.size()];
    c.exit = exits[static_cast<std::size_t>(i) % exits.size()];
    sizes[c.plate] = {c.length, c.width};
  }

  const launch::RestClient api = g->rest();
  double now_t = 0;
  launch::SimStatus sim_now;
  // Where a parked car stands against its slot's centre, as the simulator has it.
  auto record_placement = [&](Car& c) {
    const auto* slot = L.find_slot(c.slot);
    const launch::SimStatus s = g->sim_status();
    const launch::SimCar* car = s.car(c.plate);
    if (slot && car) c.placement_m = std::hypot(car->x - slot->pose.x, car->y - slot->pose.y);
  };
  auto sim_t = [&] {
    try {
      sim_now = g->sim_status();
      now_t = sim_now.t;
    } catch (const std::exception&) {
    }
    return now_t;
  };
  auto say = [&](const Car& c, bool park, const launch::JobInfo& j) {
    std::ostringstream s;
    s << "[sim " << fmt(7, 1, now_t) << " s] #" << j.id << " " << (park ? "park    " : "retrieve") << " " << c.plate << " "
      << (park ? c.entry + " -> " + (j.slot.empty() ? "?" : j.slot) : (c.slot.empty() ? "?" : c.slot) + " -> " + c.exit)
      << "  " << j.state;
    if (!j.leader.empty() && j.state == "approaching") s << " (" << j.leader << " leads, " << j.follower << " follows)";
    if (!j.reason.empty()) s << ": " << j.reason;
    log << s.str() << "\n" << std::flush;
  };

  int submitted_parks = 0;
  // A car drives into an entry bay once no car stands within a car length
  // of the bay's centre (the previous one has been carried off), as the
  // simulator sees it.
  auto bay_clear_for_park = [&](const std::string& bay) {
    const auto* b = L.find_bay(bay);
    for (const auto& c : sim_now.cars)
      if (std::hypot(c.x - b->pose.x, c.y - b->pose.y) < std::max(6.0, L.max_car.length + 1.0)) return false;
    return true;
  };
  auto bay_clear_for_retrieve = [&](const std::string& bay) {
    for (const Car& c : cars)
      if (c.exit == bay && c.retrieve_id != 0 && !c.removed && c.retrieve_end_t < 0) return false;
    return true;
  };

  auto last_svg = std::chrono::steady_clock::now() - 1h;
  auto last_line = std::chrono::steady_clock::now();
  auto write_svg = [&](const std::string& caption) {
    try {
      const launch::SimStatus s = g->sim_status();
      std::map<std::string, std::string> slots;
      const auto r = api.request("GET", "/api/v1/slots");
      const json j = json::parse(r.body, nullptr, false);
      if (j.is_object() && j.contains("slots"))
        for (const auto& x : j["slots"]) slots[x.value("id", "")] = x.value("state", "free");
      icart::demo::write_file_atomic(svg_path, icart::demo::garage_svg(L, s, slots, sizes, caption));
    } catch (const std::exception& e) {
      std::cerr << "icart-demo: map not written: " << e.what() << "\n";
    }
  };

  bool timed_out = false, stuck = false;
  auto last_progress = std::chrono::steady_clock::now();
  for (;;) {
    if (g_interrupted.load()) break;
    if (std::chrono::steady_clock::now() - wall0 > std::chrono::duration<double>(timeout_s)) {
      timed_out = true;
      break;
    }
    sim_t();
    bool all_done = true;
    // Follow every submitted job.
    for (Car& c : cars) {
      for (int k = 0; k < 2; ++k) {
        const bool park = k == 0;
        const std::int64_t id = park ? c.park_id : c.retrieve_id;
        double& end_t = park ? c.park_end_t : c.retrieve_end_t;
        std::string& st = park ? c.park_state : c.retrieve_state;
        if (id == 0 || end_t >= 0) continue;
        const auto j = api.job(id);
        if (!j) continue;
        if (j->state != st) {
          st = j->state;
          if (park && !j->slot.empty()) c.slot = j->slot;
          say(c, park, *j);
        }
        if (j->terminal()) end_t = now_t;
        if (park && j->state == "done") record_placement(c);
        // The driver takes the delivered car away once it is down.
        if (!park && !c.removed && (j->state == "returning" || j->state == "done")) {
          if (g->remove_car(c.plate).empty()) c.removed = true;
        }
        // A park given up before the car was lifted leaves the car at the bay: drive it away.
        if (park && j->terminal() && j->state != "done" && !c.removed) {
          if (g->remove_car(c.plate).empty()) c.removed = true;
        }
        if (!park && j->terminal() && j->state != "done") c.removed = true;  // stays where it is; bay free
      }
    }
    // Next arrivals: a car enters an entry bay when the bay is clear.
    for (Car& c : cars) {
      if (c.park_id != 0 || !bay_clear_for_park(c.entry)) continue;
      const std::string err = g->place_car(c.plate, c.entry, c.length, c.width, c.mass_kg);
      if (!err.empty()) {
        log << "icart-demo: cannot drive " << c.plate << " into " << c.entry << ": " << err << "\n";
        break;
      }
      c.in_sim = true;
      sim_t();  // the new car is now in the bay
      const launch::Submitted s = api.submit_park(c.plate, c.length, c.width, c.entry, "", c.mass_kg);
      if (s.status != 201 || !s.job) {
        log << "icart-demo: park " << c.plate << " refused: " << s.status << " " << s.body << "\n";
        c.park_id = -1;
        c.park_end_t = now_t;
        c.park_state = "refused";
        (void)g->remove_car(c.plate);
        c.removed = true;
        continue;
      }
      c.park_id = s.job->id;
      c.park_submit_t = sim_t();
      c.park_state = s.job->state;
      ++submitted_parks;
      say(c, true, *s.job);
      break;  // one arrival per round
    }
    // Fetches: a parked car is asked for once two more cars have arrived
    // after it (or every car has), and its exit bay is clear.
    for (std::size_t i = 0; i < cars.size(); ++i) {
      Car& c = cars[i];
      if (c.retrieve_id != 0 || c.park_state != "done") continue;
      if (!(submitted_parks >= static_cast<int>(i) + 3 || submitted_parks == cars_n)) continue;
      if (!bay_clear_for_retrieve(c.exit)) continue;
      const launch::Submitted s = api.submit_retrieve(c.plate, c.exit);
      if (s.status != 201 || !s.job) {
        log << "icart-demo: retrieve " << c.plate << " refused: " << s.status << " " << s.body << "\n";
        c.retrieve_id = -1;
        c.retrieve_end_t = now_t;
        c.retrieve_state = "refused";
        continue;
      }
      c.retrieve_id = s.job->id;
      c.retrieve_submit_t = sim_t();
      c.retrieve_state = s.job->state;
      say(c, false, *s.job);
    }
    for (const Car& c : cars) {
      const bool park_over = c.park_id != 0 && c.park_end_t >= 0;
      const bool ret_over = c.park_state != "done" ? park_over : (c.retrieve_id != 0 && c.retrieve_end_t >= 0);
      if (!park_over || !ret_over) all_done = false;
    }
    const auto now = std::chrono::steady_clock::now();
    if (now - last_svg > std::chrono::duration<double>(svg_every)) {
      last_svg = now;
      write_svg("sim t = " + fmt(0, 1, now_t) + " s");
    }
    if (now - last_line > 15s) {
      last_line = now;
      int done = 0, run = 0;
      for (const Car& c : cars) {
        done += (c.park_state == "done") + (c.retrieve_state == "done");
        run += (c.park_id > 0 && c.park_end_t < 0) + (c.retrieve_id > 0 && c.retrieve_end_t < 0);
      }
      const double wall = std::chrono::duration<double>(now - wall0).count();
      log << "icart-demo: sim " << fmt(0, 0, now_t) << " s, wall " << fmt(0, 0, wall) << " s; " << done << " of "
          << 2 * cars_n << " jobs done, " << run << " running\n"
          << std::flush;
    }
    if (all_done) break;
    // Nothing in flight and nothing submitted for a while: a failed job left
    // its car in a bay, or no pair is idle any more. Stop instead of waiting.
    int in_flight = 0;
    for (const Car& c : cars) in_flight += (c.park_id > 0 && c.park_end_t < 0) + (c.retrieve_id > 0 && c.retrieve_end_t < 0);
    if (in_flight > 0) last_progress = now;
    if (now - last_progress > 30s) {
      stuck = true;
      log << "icart-demo: nothing has run for 30 s (a bay is blocked by a car a failed job left, or no pair is idle); stopping\n";
      break;
    }
    std::this_thread::sleep_for(100ms);
  }
  const double end_t = sim_t();
  write_svg("final: sim t = " + fmt(0, 1, end_t) + " s");
  if (stay && !g_interrupted.load()) {
    log << "icart-demo: jobs over; the garage stays up for the dashboard at " << g->dashboard_url() << " (Ctrl-C to stop)\n"
        << std::flush;
    while (!g_interrupted.load()) std::this_thread::sleep_for(200ms);
  }

  // Stop everything; the simulator's end report has its monitor's contacts.
  const launch::SimStatus rep = g->stop();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  const bool have_report = g->final_report().has_value();
  const int collisions = have_report ? static_cast<int>(rep.contacts.size()) : -1;

  int done = 0, failed = 0;
  double sum_job = 0, first_t = -1, last_t = 0;
  std::vector<std::string> failures;
  for (const Car& c : cars) {
    for (int k = 0; k < 2; ++k) {
      const bool park = k == 0;
      const std::int64_t id = park ? c.park_id : c.retrieve_id;
      const std::string& st = park ? c.park_state : c.retrieve_state;
      const double t0 = park ? c.park_submit_t : c.retrieve_submit_t, t1 = park ? c.park_end_t : c.retrieve_end_t;
      if (!park && id == 0 && c.park_state != "done") continue;  // never parked: nothing to fetch
      if (id > 0 && (first_t < 0 || t0 < first_t)) first_t = t0;
      if (st == "done") {
        ++done;
        sum_job += t1 - t0;
        last_t = std::max(last_t, t1);
      } else {
        ++failed;
        failures.push_back(c.plate + " " + (park ? "park" : "retrieve") + ": " + (st.empty() ? "not run" : st));
      }
    }
  }
  // Retrieve times (submission to done), for the throughput benchmark.
  std::vector<double> rt;
  for (const Car& c : cars)
    if (c.retrieve_state == "done") rt.push_back(c.retrieve_end_t - c.retrieve_submit_t);
  std::sort(rt.begin(), rt.end());
  double rt_mean = 0;
  for (double x : rt) rt_mean += x / static_cast<double>(rt.size());
  // p95: nearest rank.
  const double rt_p95 = rt.empty() ? 0.0 : rt[static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(rt.size()))) - 1];
  std::vector<double> placed;
  for (const Car& c : cars)
    if (c.placement_m >= 0) placed.push_back(1000 * c.placement_m);
  std::sort(placed.begin(), placed.end());
  const double place_median = placed.empty() ? -1.0 : placed[(placed.size() - 1) / 2];
  const double place_max = placed.empty() ? -1.0 : placed.back();
  const double span = last_t - std::max(0.0, first_t);
  const double cph = done > 0 && span > 0 ? done * 3600.0 / span : 0.0;
  const double mean = done > 0 ? sum_job / done : 0.0;
  if (as_json) {
    json j{{"jobs_done", done},
           {"jobs_failed", failed},
           {"collisions", collisions},
           {"cars_per_hour", std::round(cph * 10) / 10},
           {"mean_job_s", std::round(mean * 10) / 10},
           {"retrieves_done", rt.size()},
           {"retrieve_mean_s", std::round(rt_mean * 10) / 10},
           {"retrieve_p95_s", std::round(rt_p95 * 10) / 10},
           {"min_carried_clearance_m", std::round(rep.min_carried_clearance_m * 1000) / 1000},
           {"placement_error_median_mm", std::round(place_median * 10) / 10},
           {"placement_error_max_mm", std::round(place_max * 10) / 10},
           {"sim_s", std::round(end_t * 10) / 10},
           {"wall_s", std::round(wall * 10) / 10},
           {"pairs", g->pairs()},
           {"db", g->db_path()},
           {"dashboard", g->dashboard_url()},
           {"svg", svg_path}};
    if (timed_out) j["timed_out"] = true;
    if (stuck) j["stuck"] = true;
    if (g_interrupted.load()) j["interrupted"] = true;
    std::cout << j.dump() << std::endl;
  } else {
    std::cout << "\nicart-demo: summary (times are simulated)\n"
              << "  jobs done      " << done << " of " << done + failed << " (failed " << failed << ")\n"
              << "  cars per hour  " << fmt(0, 1, cph) << "  (jobs done per simulated hour, first submission to last job done)\n"
              << "  mean job time  " << fmt(0, 1, mean) << " s  (submission to done)\n"
              << "  collisions     " << (collisions < 0 ? std::string("unknown (no simulator report)") : std::to_string(collisions))
              << "  (the simulator's FCL monitor)\n"
              << "  car clearance  "
              << (rep.min_carried_clearance_m < 0 ? std::string("none carried")
                                                  : fmt(0, 1, 100 * rep.min_carried_clearance_m) + " cm (" +
                                                        rep.min_carried_clearance_robot + " / " +
                                                        rep.min_carried_clearance_car + ")")
              << "  (a robot to the car it carried; the dock gap less the couplings' give)\n"
              << "  placement      "
              << (placed.empty() ? std::string("no car parked")
                                 : "median " + fmt(0, 1, place_median) + " mm, max " + fmt(0, 1, place_max) + " mm")
              << "  (each parked car's centre from its slot's, as the simulator has it)\n"
              << "  simulated      " << fmt(0, 1, end_t) << " s in " << fmt(0, 1, wall) << " s of wall time ("
              << fmt(0, 1, wall > 0 ? end_t / wall : 0) << "x)\n"
              << "  database       " << g->db_path() << "  (left for inspection: sqlite3 " << g->db_path()
              << " 'select id,kind,plate,state,slot from jobs')\n"
              << "  dashboard      " << g->dashboard_url() << "  (served while the demo ran; --stay keeps it up)\n"
              << "  map            " << svg_path << "\n";
    for (const auto& f : failures) std::cout << "  FAILED         " << f << "\n";
    for (const auto& c : rep.contacts) std::cout << "  CONTACT        t=" << fmt(0, 2, c.t) << " s " << c.a << " / " << c.b << "\n";
    if (timed_out) std::cout << "  TIMED OUT after " << timeout_s << " s\n";
    if (stuck) std::cout << "  STUCK          nothing could run any more\n";
    if (g_interrupted.load()) std::cout << "  INTERRUPTED\n";
  }
  if (g_interrupted.load()) return 130;
  return failed == 0 && collisions == 0 && !timed_out ? 0 : 1;
}
