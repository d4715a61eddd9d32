// icart-bench-control: cost of one leader step and one follower step, and the
// real-time factor of the whole in-process experiment (controllers + rig).
// Targets (issue 2): under 250 ns per step; over 1000x real time.
#include "icart/control/controllers.hpp"
#include "icart/control/impedance.hpp"
#include "icart/control/quintic.hpp"
#include "icart/experiment/experiment.hpp"

#include <benchmark/benchmark.h>
#include <ctime>

using namespace icart;
using control::Vec3;

namespace {
control::ControllerParams params(control::Compensation mode) {
  auto c = experiment::defaultConfig().controller;
  c.mode = mode;
  return c;
}
}  // namespace

static void BM_ImpedanceStep(benchmark::State& st) {
  const control::ImpedanceModel m(params(control::Compensation::kOn).impedance, 1e-3);
  control::ImpedanceModel::State s;
  Vec3 f(1.0, -40.0, 0.1);
  for (auto _ : st) {
    m.step(s, f);
    benchmark::DoNotOptimize(s);
    f.x() = -f.x();
  }
}
BENCHMARK(BM_ImpedanceStep);

static void BM_LeaderStep(benchmark::State& st) {
  const control::LeaderController l(params(static_cast<control::Compensation>(st.range(0))));
  auto s = l.initial(Vec3::Zero());
  const control::QuinticMove mv(Vec3::Zero(), Vec3(0, 1, 0), 20.0);
  long k = 0;
  for (auto _ : st) {
    const auto r = mv.at(static_cast<double>(k++ % 20000) * 1e-3);
    const Vec3 x = r.pos + Vec3(0, -0.02, 0);
    benchmark::DoNotOptimize(l.step(s, r.pos, r.vel, x, Vec3(0.3, -43.0, 0.1)));
  }
}
BENCHMARK(BM_LeaderStep)->Arg(static_cast<int>(control::Compensation::kOn))->Arg(static_cast<int>(control::Compensation::kImproved));

static void BM_FollowerStep(benchmark::State& st) {
  const control::FollowerController f(params(control::Compensation::kOn));
  auto s = f.initial(Vec3::Zero());
  Vec3 dx_fr(0.0, -0.043, 0.0);
  for (auto _ : st) {
    benchmark::DoNotOptimize(f.step(s, dx_fr, Vec3(-0.3, -43.0, 0.1)));
    dx_fr.x() = -dx_fr.x();
  }
}
BENCHMARK(BM_FollowerStep);

namespace {
double threadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
}  // namespace

// The in-process experiment: 30 s of simulated time per iteration. The
// factor is given against this thread's CPU time (what the code costs) and
// against the wall clock (what it got on this machine, other load included).
static void BM_ExperimentRealTimeFactor(benchmark::State& st) {
  const auto cfg = experiment::defaultConfig();
  double sim = 0.0, wall = 0.0, cpu = 0.0;
  for (auto _ : st) {
    const double c0 = threadCpuSeconds();
    const auto r = experiment::run(cfg, control::Compensation::kOn, false);
    cpu += threadCpuSeconds() - c0;
    sim += r.summary.sim_time_s;
    wall += r.summary.wall_time_s;
  }
  st.counters["rtf_cpu"] = sim / cpu;
  st.counters["rtf_wall"] = sim / wall;
  st.counters["us_per_tick_cpu"] = 1e6 * cpu / (sim * cfg.control_rate);
}
BENCHMARK(BM_ExperimentRealTimeFactor)->Unit(benchmark::kMillisecond)->MinTime(2.0);

BENCHMARK_MAIN();
