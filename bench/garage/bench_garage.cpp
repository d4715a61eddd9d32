// icart-bench-garage: the garage's throughput, in lockstep and simulated
// time, for 1, 2, 4 and 6 pairs in garages/large.json.
//
// Each run is one icart-demo (the workload: cars arrive at the entry bays as
// soon as a bay is clear, are parked, and are fetched to the exit bays once
// two more cars have arrived after them) with `--pairs P1..Pn --cars
// cars_per_pair * n --json`, on its own garage (server, lockstep simulator,
// agents). Printed as one JSON object: per pair count, cars per hour (jobs
// done per simulated hour), mean and p95 retrieve time (submission to done,
// simulated s), mean job time, jobs failed and collisions, with the wall
// time and the load average, since the simulator's speed (not the figures,
// which are in simulated time) depends on the machine's load.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string self_dir() {
  std::error_code ec;
  const auto p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(".") : p.parent_path().string();
}

double load1() {
  std::ifstream f("/proc/loadavg");
  double l = 0;
  f >> l;
  return l;
}

std::string shell_quote(const std::string& s) {
  std::string o = "'";
  for (char c : s) o += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return o + "'";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"icart-bench-garage: cars per hour and retrieve times for 1, 2, 4, 6 pairs (lockstep, simulated time)"};
  std::string garage = "garages/large.json", out = "out/bench-garage";
  std::vector<int> pair_counts = {1, 2, 4, 6};
  int cars_per_pair = 3;
  double timeout_s = 3000;
  app.add_option("--garage", garage, "Garage file")->capture_default_str();
  app.add_option("--pairs", pair_counts, "Pair counts to measure")->capture_default_str();
  app.add_option("--cars-per-pair", cars_per_pair, "Cars per pair (each is parked, then retrieved)")->capture_default_str();
  app.add_option("--timeout", timeout_s, "Per run, wall seconds")->capture_default_str();
  app.add_option("--out", out, "Where each run's map, DB and logs go")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  const std::string demo = (fs::path(self_dir()) / "icart-demo").string();
  json runs = json::array();
  int rc = 0;
  for (int n : pair_counts) {
    std::string pairs;
    for (int i = 1; i <= n; ++i) pairs += (i > 1 ? "," : "") + std::string("P") + std::to_string(i);
    const std::string dir = (fs::path(out) / ("pairs-" + std::to_string(n))).string();
    const std::string cmd = shell_quote(demo) + " --garage " + shell_quote(garage) + " --pairs " + pairs + " --cars " +
                            std::to_string(cars_per_pair * n) + " --timeout " + std::to_string(timeout_s) + " --out " +
                            shell_quote(dir) + " --json 2>" + shell_quote(dir + ".log");
    fs::create_directories(out);
    const double l0 = load1();
    std::FILE* p = ::popen(cmd.c_str(), "r");
    std::string text;
    if (p) {
      char buf[4096];
      std::size_t k;
      while ((k = std::fread(buf, 1, sizeof buf, p)) > 0) text.append(buf, k);
      const int st = ::pclose(p);
      if (st != 0) rc = 1;
    }
    json r = json::parse(text, nullptr, false);
    json row{{"pairs", n}, {"cars", cars_per_pair * n}, {"load_avg_1m_before", l0}, {"load_avg_1m_after", load1()}};
    if (r.is_object()) {
      for (const char* k : {"cars_per_hour", "retrieve_mean_s", "retrieve_p95_s", "mean_job_s", "jobs_done", "jobs_failed",
                            "collisions", "min_carried_clearance_m", "placement_error_median_mm",
                            "placement_error_max_mm", "sim_s", "wall_s"})
        if (r.contains(k)) row[k] = r[k];
    } else {
      row["error"] = "icart-demo gave no summary; see " + dir + ".log";
      rc = 1;
    }
    std::cerr << row.dump() << "\n";
    runs.push_back(row);
  }
  std::cout << json{{"bench", "garage"}, {"garage", garage}, {"clock", "lockstep"}, {"time", "simulated"}, {"runs", runs}}.dump(2)
            << std::endl;
  return rc;
}
