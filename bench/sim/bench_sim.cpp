// icart-bench-sim: the simulator and agents' speed and timing.
//   lockstep_rtf      simulated / wall time of the paper's 30 s transport
//                     through icart-sim + 2 icart-agent in lockstep over
//                     loopback (median of --runs)
//   rt_period_*_us    error of the 1 kHz loop's period |t_k - t_{k-1} - 1 ms|
//                     for each way of waiting Linux offers; rt_period_p99_us
//                     is the agent's recommended configuration (--rt)
//   realtime_*        icart-sim and 2 agents in real-time mode: the agents'
//                     wake-up lateness and the simulator's period error
// Prints one JSON object.
#include "icart/robot_agent/rt.hpp"
#include "icart/sim/rig_launch.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <pthread.h>
#include <string>
#include <thread>
#include <time.h>
#include <unistd.h>
#include <vector>

namespace ra = icart::robot_agent;
using nlohmann::ordered_json;

namespace {

struct Stats {
  double p50 = 0, p99 = 0, p999 = 0, max = 0;
};

Stats stats(std::vector<double> v) {
  Stats s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  auto at = [&](double p) { return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size())))]; };
  s.p50 = at(0.5);
  s.p99 = at(0.99);
  s.p999 = at(0.999);
  s.max = v.back();
  return s;
}

ordered_json toJson(const Stats& s) { return {{"p50_us", s.p50}, {"p99_us", s.p99}, {"p999_us", s.p999}, {"max_us", s.max}}; }

double nowUs() {
  timespec t{};
  ::clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<double>(t.tv_sec) * 1e6 + static_cast<double>(t.tv_nsec) * 1e-3;
}

enum class Wait { kRelativeSleep, kAbsolute, kAbsoluteSpinTail };

// Runs a 1 kHz loop for n periods on a fresh thread; returns |period - 1 ms| samples [us].
std::vector<double> loop(Wait w, bool lock, bool fifo, int n, ra::RtSetupResult& setup) {
  std::vector<double> err;
  err.reserve(static_cast<std::size_t>(n));
  std::thread t([&] {
    setup = ra::rtSetup(lock, fifo);
    ra::PeriodicClock clock(1e-3, w == Wait::kAbsoluteSpinTail ? 150 : 0);
    double last = nowUs();
    for (int k = 0; k < n; ++k) {
      if (w == Wait::kRelativeSleep) std::this_thread::sleep_for(std::chrono::microseconds(1000));
      else (void)clock.wait();
      const double now = nowUs();
      err.push_back(std::abs(now - last - 1000.0));
      last = now;
    }
  });
  t.join();
  return err;
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 3, periods = 5000;
  double rt_seconds = 3.0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--runs" && i + 1 < argc) runs = std::atoi(argv[++i]);
    else if (a == "--periods" && i + 1 < argc) periods = std::atoi(argv[++i]);
    else if (a == "--rt-seconds" && i + 1 < argc) rt_seconds = std::atof(argv[++i]);
    else {
      std::cerr << "usage: icart-bench-sim [--runs N] [--periods N] [--rt-seconds S]\n";
      return 2;
    }
  }
  const std::string bin = std::filesystem::read_symlink("/proc/self/exe").parent_path().string();
  ordered_json out;

  // Lockstep real-time factor of the 30 s transport through the processes.
  std::vector<double> rtf;
  for (int r = 0; r < runs; ++r) {
    std::string tmpl = (std::filesystem::temp_directory_path() / "icart-bench-sim-XXXXXX").string();
    if (!::mkdtemp(tmpl.data())) return 2;
    icart::sim::RigLaunch l;
    l.bin_dir = bin;
    l.work_dir = tmpl;
    const auto res = icart::sim::launchRig(l);
    const auto rep = nlohmann::json::parse(res.sim_report.empty() ? "{}" : res.sim_report);
    if (res.sim_rc != 0 || !rep.contains("wall_s")) {
      std::cerr << "icart-bench-sim: the lockstep run failed (see " << tmpl << ")\n";
      return 1;
    }
    rtf.push_back(30.0 / rep["wall_s"].get<double>());
    std::filesystem::remove_all(tmpl);
  }
  std::sort(rtf.begin(), rtf.end());
  out["lockstep_rtf"] = rtf[rtf.size() / 2];
  out["lockstep_rtf_runs"] = rtf;

  // The 1 kHz loop's period error, for each way of waiting.
  struct Variant {
    const char* name;
    Wait w;
    bool lock, fifo;
  };
  const Variant variants[] = {
      {"relative_sleep", Wait::kRelativeSleep, false, false},
      {"abs_deadline", Wait::kAbsolute, false, false},
      {"abs_deadline_mlockall", Wait::kAbsolute, true, false},
      {"abs_deadline_mlockall_fifo", Wait::kAbsolute, true, true},
      {"abs_deadline_spin_tail_150us_mlockall", Wait::kAbsoluteSpinTail, true, false},
      {"abs_deadline_spin_tail_150us_mlockall_fifo", Wait::kAbsoluteSpinTail, true, true},
  };
  ordered_json rt;
  double chosen = 1e18;
  std::string chosen_name;
  for (const auto& v : variants) {
    ra::RtSetupResult setup;
    const Stats s = stats(loop(v.w, v.lock, v.fifo, periods, setup));
    ordered_json j = toJson(s);
    if (v.lock) j["mlockall"] = setup.mlockall;
    if (v.fifo) j["sched_fifo"] = setup.sched_fifo;
    if (!setup.detail.empty()) j["refused"] = setup.detail;
    rt[v.name] = j;
    // The headline is the best way of waiting this machine permits now.
    if (v.w != Wait::kRelativeSleep && (!v.fifo || setup.sched_fifo) && s.p99 < chosen) {
      chosen = s.p99;
      chosen_name = v.name;
    }
  }
  out["rt_period_p99_us"] = chosen;
  out["rt_period_p99_us_is"] = chosen_name;
  {
    std::FILE* f = std::fopen("/proc/loadavg", "r");
    double l1 = 0;
    if (f && std::fscanf(f, "%lf", &l1) == 1) out["loadavg_1min"] = l1;
    if (f) std::fclose(f);
  }
  out["rt_period"] = rt;

  // Real-time mode through the processes.
  {
    std::string tmpl = (std::filesystem::temp_directory_path() / "icart-bench-sim-XXXXXX").string();
    if (!::mkdtemp(tmpl.data())) return 2;
    icart::sim::RigLaunch l;
    l.bin_dir = bin;
    l.work_dir = tmpl;
    l.lockstep = false;
    l.sim_args = {"--duration", std::to_string(rt_seconds)};
    l.leader_args = {"--rt-lock-memory", "--rt-fifo"};
    l.sim_args.insert(l.sim_args.end(), {"--rt-lock-memory", "--rt-fifo"});
    l.follower_args = l.leader_args;
    const auto res = icart::sim::launchRig(l);
    ordered_json j;
    if (!res.sim_report.empty()) {
      const auto rep = nlohmann::json::parse(res.sim_report);
      j["sim_period_p50_us"] = rep.value("rt_period_p50_us", 0.0);
      j["sim_period_p99_us"] = rep.value("rt_period_p99_us", 0.0);
      j["sim_period_max_us"] = rep.value("rt_period_max_us", 0.0);
      j["final_car_y_m"] = rep["final_car_pose"][1];
    }
    for (const auto* lines : {&res.leader_lines, &res.follower_lines})
      for (const auto& line : *lines) {
        const auto e = nlohmann::json::parse(line, nullptr, false);
        if (e.is_object() && e.value("event", "") == "end")
          j[e.value("id", "?") + "_wake_late_p99_us"] = e.value("wake_late_p99_us", 0.0);
      }
    out["realtime"] = j;
    std::filesystem::remove_all(tmpl);
  }
  std::cout << out.dump() << std::endl;
  return 0;
}
