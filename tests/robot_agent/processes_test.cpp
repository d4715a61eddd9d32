// icart-sim and two icart-agent as real processes on 127.0.0.1, in lockstep:
// link loss, silence, a killed follower, cancel, sensor noise, determinism,
// and icart-experiment --processes against the in-process run. Nothing here
// depends on wall-clock timing.
#include "icart/experiment/config.hpp"
#include "icart/hw/protocol.hpp"
#include "icart/sim/process.hpp"
#include "icart/sim/rig_launch.hpp"
#include "icart/sim/rig_server.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace fs = std::filesystem;
using nlohmann::json;
using icart::sim::RigLogRecord;

namespace {

std::string binDir() {
  const char* b = std::getenv("ICART_BIN_DIR");
  return b ? b : "build/bin";
}

fs::path freshDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("icart-agent-test-" + std::to_string(::getpid())) / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

struct RigRun {
  json report;
  std::vector<RigLogRecord> log;
  icart::sim::RigLaunchResult raw;
  fs::path dir;
};

RigRun launch(const std::string& name, icart::experiment::ExperimentConfig cfg, std::vector<std::string> leader_args = {},
           std::vector<std::string> follower_args = {}, const std::string& mode = "on") {
  RigRun r;
  r.dir = freshDir(name);
  std::ofstream(r.dir / "sim.json") << icart::sim::rig_config_json(icart::experiment::rig_config(cfg));
  std::ofstream(r.dir / "agent.json") << icart::robot_agent::agent_config_json(icart::experiment::agent_config(cfg));
  icart::sim::RigLaunch l;
  l.bin_dir = binDir();
  l.work_dir = r.dir.string();
  l.sim_config_path = (r.dir / "sim.json").string();
  l.agent_config_path = (r.dir / "agent.json").string();
  l.compensation = mode;
  l.leader_args = std::move(leader_args);
  l.follower_args = std::move(follower_args);
  l.timeout_ms = 120000;
  r.raw = icart::sim::launchRig(l);
  EXPECT_EQ(r.raw.sim_rc, 0) << "see " << r.dir;
  r.report = json::parse(r.raw.sim_report.empty() ? "{}" : r.raw.sim_report);
  r.log = icart::sim::readRigLog(r.raw.log_path);
  return r;
}

icart::experiment::ExperimentConfig baseConfig() { return icart::experiment::defaultConfig(); }

// max |x_d - x_ef| along y over the transport: the move (1 s to 21 s) and
// 2 s of settling. After that the car rests on stiction and the estimate is
// no longer driven by the move (see docs/agent.md, "Known behaviour").
double maxEstimationError(const std::vector<RigLogRecord>& log, double t_end = 23.0) {
  double m = 0;
  for (const auto& r : log)
    if (r.t <= t_end) m = std::max(m, std::abs(r.estimate[0][1] - r.estimate[1][1]));
  return m;
}

std::string causeOf(const json& report, int robot) {
  return report["robots"][robot].value("stop_cause", std::string("none"));
}

// Speed of the car centre over the last 100 ticks [m/s].
double finalCarSpeed(const std::vector<RigLogRecord>& log) {
  const auto& a = log[log.size() - 101];
  const auto& b = log.back();
  return std::hypot(b.car[0] - a.car[0], b.car[1] - a.car[1]) / (b.t - a.t);
}

}  // namespace

TEST(AgentProcesses, TransportCompletesAtZeroTenAndThirtyPercentLinkDrop) {
  double err[3];
  const double drops[3] = {0.0, 0.1, 0.3};
  for (int i = 0; i < 3; ++i) {
    const std::string d = std::to_string(drops[i]);
    const RigRun r = launch("drop" + std::to_string(i), baseConfig(), {"--link-drop", d, "--link-seed", "11"},
                         {"--link-drop", d, "--link-seed", "12"});
    ASSERT_TRUE(r.report.contains("robots"));
    EXPECT_EQ(causeOf(r.report, 0), "none") << "drop " << d;
    EXPECT_EQ(causeOf(r.report, 1), "none") << "drop " << d;
    EXPECT_EQ(r.report["collisions"], 0);
    const double y = r.report["final_car_pose"][1];
    EXPECT_NEAR(y, 1.0, 0.03) << "drop " << d;  // as without loss: ~19 mm short (the compliance offset)
    err[i] = maxEstimationError(r.log);
    std::cout << "drop " << d << ": final y " << y << " m, max |x_d - x_ef| over the transport " << 1000 * err[i]
              << " mm, over the whole run " << 1000 * maxEstimationError(r.log, 1e9) << " mm\n";
  }
  // ~9.7 mm without loss with the estimator gains a = b = 2 (5.9 mm with 4, 4).
  EXPECT_LT(err[0], 0.016);
  EXPECT_LT(err[1], 0.016);  // bounded at 10 %: the 50 Hz hold barely matters during the move
  EXPECT_LT(err[2], 0.020);
}

TEST(AgentProcesses, LinkSilenceBringsBothRobotsToASafeStop) {
  const RigRun r = launch("silence", baseConfig(), {"--link-silence-after", "6"});
  EXPECT_EQ(causeOf(r.report, 1), "link lost");
  EXPECT_EQ(causeOf(r.report, 0), "partner stopped");
  const long last_sent = 6000;  // the last dx_fr left at tick 5980 (< 6000)
  const long stop = r.report["robots"][1]["stop_tick"];
  EXPECT_GT(stop, last_sent - 20 + 200);
  EXPECT_LE(stop, last_sent + 201 + 1);
  EXPECT_TRUE(r.report["robots"][0].contains("still_tick"));
  EXPECT_TRUE(r.report["robots"][1].contains("still_tick"));
  EXPECT_EQ(r.report["collisions"], 0);
  EXPECT_LT(finalCarSpeed(r.log), 1e-4);  // kept lifted and still
  EXPECT_EQ(r.log.back().alive[0] + r.log.back().alive[1], 2);
}

TEST(AgentProcesses, KilledFollowerStopsTheLeaderWithinTheTimeoutWithoutCollision) {
  const RigRun r = launch("killed", baseConfig(), {}, {"--die-at", "8"});
  ASSERT_TRUE(r.report["robots"][1].contains("lost_tick"));
  const long lost = r.report["robots"][1]["lost_tick"];
  EXPECT_NEAR(lost, 8000, 2);
  ASSERT_TRUE(r.report["robots"][0].contains("stop_tick"));
  const long stop = r.report["robots"][0]["stop_tick"];
  EXPECT_LE(stop - lost, 201);  // the last heartbeat was at most 20 ticks before the kill
  EXPECT_EQ(causeOf(r.report, 0), "link lost");
  EXPECT_TRUE(r.report["robots"][0].contains("still_tick"));
  EXPECT_EQ(r.report["collisions"], 0) << r.report.dump();
  EXPECT_LT(finalCarSpeed(r.log), 1e-4);
}

TEST(AgentProcesses, CancelStopsBothWithTheCarLiftedAndStill) {
  const RigRun r = launch("cancel", baseConfig(), {"--cancel-at", "9"});
  EXPECT_EQ(causeOf(r.report, 0), "cancel");
  EXPECT_EQ(causeOf(r.report, 1), "partner stopped");
  EXPECT_EQ(r.report["robots"][0]["stop_tick"], 9000);
  EXPECT_EQ(r.report["collisions"], 0);
  EXPECT_LT(finalCarSpeed(r.log), 1e-4);
  // The leader printed its stop with the cause.
  bool printed = false;
  for (const auto& line : r.raw.leader_lines) printed |= line.find("\"cause\":\"cancel\"") != std::string::npos;
  EXPECT_TRUE(printed);
}

TEST(AgentProcesses, InternalForceLimitStopsThePair) {
  const RigRun r = launch("force", baseConfig(), {"--max-force", "30"});
  EXPECT_EQ(causeOf(r.report, 0), "internal force limit");
  EXPECT_EQ(causeOf(r.report, 1), "partner stopped");
  EXPECT_EQ(r.report["collisions"], 0);
  EXPECT_LT(finalCarSpeed(r.log), 1e-4);
}

TEST(AgentProcesses, SensorNoiseLeavesTheTransportBounded) {
  auto cfg = baseConfig();
  cfg.rig.noise.force = 3.0;
  cfg.rig.noise.moment = 1.0;
  cfg.rig.noise.steer = 0.002;
  cfg.rig.noise.wheel_rate = 0.01;
  const RigRun r = launch("noise", cfg);
  EXPECT_EQ(causeOf(r.report, 0), "none");
  EXPECT_EQ(causeOf(r.report, 1), "none");
  EXPECT_EQ(r.report["collisions"], 0);
  EXPECT_NEAR(r.report["final_car_pose"][1].get<double>(), 1.0, 0.04);
  EXPECT_LT(maxEstimationError(r.log), 0.016);  // ~10 mm at the estimator gains a = b = 2 (as without noise)
}

TEST(AgentProcesses, TwoLockstepRunsGiveIdenticalLogs) {
  auto cfg = baseConfig();
  cfg.rig.noise.force = 2.0;
  cfg.rig.noise.wheel_rate = 0.005;
  const std::vector<std::string> la = {"--link-drop", "0.1", "--link-seed", "5"};
  const RigRun a = launch("det-a", cfg, la), b = launch("det-b", cfg, la);
  auto bytes = [](const std::string& p) {
    std::ifstream f(p, std::ios::binary);
    std::stringstream s;
    s << f.rdbuf();
    return s.str();
  };
  const std::string la_bytes = bytes(a.raw.log_path), lb_bytes = bytes(b.raw.log_path);
  EXPECT_GT(la_bytes.size(), 30000 * sizeof(RigLogRecord));
  EXPECT_TRUE(la_bytes == lb_bytes) << "lockstep logs differ";
  EXPECT_EQ(a.report["final_car_pose"], b.report["final_car_pose"]);
}

namespace {
json experiment(const std::vector<std::string>& args) {
  std::vector<std::string> argv = {binDir() + "/icart-experiment"};
  argv.insert(argv.end(), args.begin(), args.end());
  icart::sim::ChildProcess p(argv);
  std::string line, last;
  while (p.readLine(line, 120000)) last = line;
  EXPECT_EQ(p.wait(10000), 0);
  return json::parse(last);
}
}  // namespace

// Stated tolerance of --processes against the in-process run: the link has
// one tick of latency across processes, so with the config's latency 0
// positions and errors agree to 0.5 mm and forces to 0.5 N; with latency >= 1
// the two are the same run, bit for bit.
TEST(AgentProcesses, ExperimentThroughProcessesMatchesInProcess) {
  const json in = experiment({}), pr = experiment({"--processes"});
  for (const char* k : {"shortfall_mm", "final_error_mm", "max_estimation_error_mm", "final_estimation_error_mm",
                        "compliance_shortfall_mm", "reference_shift_mm"})
    EXPECT_NEAR(in[k].get<double>(), pr[k].get<double>(), 0.5) << k;
  for (const char* k : {"leader_force_N", "follower_force_N", "max_internal_force_N", "friction_N"})
    EXPECT_NEAR(in[k].get<double>(), pr[k].get<double>(), 0.5) << k;
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(in["final_pose"][i].get<double>(), pr["final_pose"][i].get<double>(), 5e-4);
  EXPECT_EQ(in["converged"], pr["converged"]);
  EXPECT_EQ(in["mode"], pr["mode"]);
  EXPECT_EQ(in["sim_time_s"], pr["sim_time_s"]);

  const fs::path d = freshDir("latency1");
  auto cfg = baseConfig();
  cfg.link_latency_ticks = 1;
  std::ofstream(d / "c.json") << icart::experiment::toJson(cfg);
  json a = experiment({"--config", (d / "c.json").string(), "--compensation", "improved"});
  json b = experiment({"--config", (d / "c.json").string(), "--compensation", "improved", "--processes"});
  for (auto* j : {&a, &b}) {
    j->erase("wall_time_s");
    j->erase("real_time_factor");
  }
  EXPECT_EQ(a.dump(), b.dump());
}
