// The agent's control loop body is real-time safe: GarageExecutor::step of
// both robots of a pair through a lift, a transport (the paper's
// controllers, the partner link's send, the telemetry push, progress
// events), a cancel with its paced stop along the path, and the hold, does
// no heap allocation and takes no mutex. The same counting technique as
// tests/control/realtime_test.cpp (malloc/calloc/realloc and
// pthread_mutex_lock replaced in this binary), armed only around the
// executors' steps: the simulated garage around them may allocate.
#include "icart/experiment/config.hpp"
#include "icart/robot_agent/garage.hpp"
#include "icart/robot_agent/link.hpp"
#include "icart/sim/garage_world.hpp"
#include "icart/sim/net.hpp"

#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <dlfcn.h>
#include <mutex>
#include <pthread.h>
#include <vector>

extern "C" void* __libc_malloc(size_t);
extern "C" void* __libc_calloc(size_t, size_t);
extern "C" void* __libc_realloc(void*, size_t);

namespace {
std::atomic<bool> g_armed{false};
std::atomic<long> g_allocs{0};
std::atomic<long> g_locks{0};
using LockFn = int (*)(pthread_mutex_t*);
LockFn g_real_lock = nullptr;
}  // namespace

extern "C" void* malloc(size_t n) {
  if (g_armed.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(n);
}
extern "C" void* calloc(size_t a, size_t b) {
  if (g_armed.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(a, b);
}
extern "C" void* realloc(void* p, size_t n) {
  if (g_armed.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(p, n);
}
extern "C" int pthread_mutex_lock(pthread_mutex_t* m) {
  if (g_armed.load(std::memory_order_relaxed)) g_locks.fetch_add(1, std::memory_order_relaxed);
  if (!g_real_lock) g_real_lock = reinterpret_cast<LockFn>(dlsym(RTLD_NEXT, "pthread_mutex_lock"));
  return g_real_lock(m);
}

using namespace icart::robot_agent;
using icart::control::Vec3;

namespace {

std::string source() {
  const char* s = std::getenv("ICART_SOURCE_DIR");
  return s ? s : ".";
}

// The car's path: an arc of radius 3 m to the left at 0.5 m/s.
std::vector<TrajPoint> arc(const Vec3& start) {
  std::vector<TrajPoint> out;
  const double R = 3.0, v = 0.5, a = 0.25;
  for (double t = 0; t <= 12.0 + 1e-9; t += 0.1) {
    const double ta = v / a;
    const double s = t < ta ? 0.5 * a * t * t : 0.5 * a * ta * ta + v * (t - ta);
    const double sp = std::min(v, a * t), th = s / R;
    out.push_back({t, start.x() + R * std::sin(th), start.y() + R * (1 - std::cos(th)), th, sp * std::cos(th),
                   sp * std::sin(th), sp / R});
  }
  return out;
}

}  // namespace

TEST(AgentRealTime, TheCountersSeeAllocationsAndLocks) {
  std::mutex m;
  g_allocs = 0;
  g_locks = 0;
  g_armed = true;
  std::vector<double> v(100);
  { std::lock_guard<std::mutex> l(m); }
  g_armed = false;
  EXPECT_GE(g_allocs.load(), 1);
  EXPECT_GE(g_locks.load(), 1);
}

TEST(AgentRealTime, GarageExecutorStepsThroughATransportAndItsPacedStopNeverAllocateOrLock) {
  static_assert(noexcept(std::declval<GarageExecutor&>().step(std::declval<const TickInput&>(),
                                                                std::declval<PartnerLink&>())));
  icart::sim::GarageWorldOptions wo;
  wo.layout = icart::layout::load_layout(source() + "/garages/demo.json");
  const Vec3 car(20.0, 6.0, 0.0);
  wo.cars.push_back({"C1", car, 4.6, 1.85});
  icart::sim::GarageWorld world(wo);
  icart::layout::CarSpec spec = wo.layout.max_car;
  spec.length = 4.6;
  spec.width = 1.85;
  const double off = icart::layout::dock_offset(wo.layout.robot, spec);
  const auto cfg = icart::experiment::defaultConfig();
  AgentParams params;
  params.controller = cfg.controller;
  params.controller.dt = 1e-3;
  params.tracker = cfg.tracker;
  params.geometry = cfg.rig.geometry;
  params.coupling_stiffness = cfg.rig.coupling.stiffness;
  std::array<PartnerLink, 2> link{PartnerLink{"127.0.0.1", 0}, PartnerLink{"127.0.0.1", 0}};
  std::array<Vec3, 2> dock{Vec3(0, off, 0), Vec3(0, -off, 0)};
  std::vector<std::unique_ptr<GarageExecutor>> exec;
  for (int i = 0; i < 2; ++i) {
    world.setRobotPose(i, icart::control::compose(car, dock[static_cast<std::size_t>(i)]));
    exec.push_back(std::make_unique<GarageExecutor>(params, world.basePose(i)));
  }
  auto submit = [&](int i, StepKind kind, std::vector<TrajPoint> traj, double start_s) {
    StepPlan* p = exec[static_cast<std::size_t>(i)]->acquire();
    ASSERT_NE(p, nullptr);
    p->job_id = 1;
    std::snprintf(p->step_id.data(), p->step_id.size(), "1:step");
    p->kind = kind;
    p->role = i == 0 ? Role::kLeader : Role::kFollower;
    p->traj = std::move(traj);
    p->start_s = start_s;
    p->partner = icart::sim::net::makePeer("127.0.0.1", link[static_cast<std::size_t>(1 - i)].port());
    AgentParams ap = params;
    ap.base_in_car = dock[static_cast<std::size_t>(i)];
    exec[static_cast<std::size_t>(i)]->prepare(*p, ap);
    exec[static_cast<std::size_t>(i)]->submit(p);
  };
  submit(0, StepKind::kLift, {}, -1);
  submit(1, StepKind::kLift, {}, -1);
  submit(0, StepKind::kTransport, arc(car), 3.0);
  submit(1, StepKind::kTransport, {}, 3.0);
  long allocs = 0, locks = 0, steps = 0, telemetry = 0, events = 0;
  bool stopping_seen = false;
  std::uint64_t tick = 0;
  for (; tick < 20000; ++tick) {
    std::array<CommandSample, 2> c;
    for (std::size_t i = 0; i < 2; ++i) {
      TickInput in;
      in.sensor.tick = tick;
      in.sensor.t = static_cast<double>(tick) * 1e-3;
      in.sensor.encoders = world.encoders(static_cast<int>(i));
      in.sensor.wrench = world.sensorWrench(static_cast<int>(i));
      in.sensor.lifted = world.lifted(static_cast<int>(i));
      in.cancel = i == 0 && tick == 9000;  // 6 s into the transport
      g_allocs = 0;
      g_locks = 0;
      g_armed = true;
      while (in.n_link < static_cast<int>(in.link.size()) && link[i].receive(in.link[static_cast<std::size_t>(in.n_link)]))
        ++in.n_link;
      c[i] = exec[i]->step(in, link[i]);
      g_armed = false;
      allocs += g_allocs;
      locks += g_locks;
      ++steps;
      stopping_seen |= c[i].state == icart::sim::hw::AgentState::kStopping;
    }
    // The I/O thread's side, outside the guard.
    TelemetryPoint tp;
    StepEvent e;
    for (auto& x : exec) {
      while (x->popTelemetry(tp)) ++telemetry;
      while (x->popEvent(e)) ++events;
    }
    for (int i = 0; i < 2; ++i) world.command(i, c[static_cast<std::size_t>(i)].casters, c[static_cast<std::size_t>(i)].lift);
    world.step(1e-3);
  }
  EXPECT_EQ(allocs, 0) << "over " << steps << " steps";
  EXPECT_EQ(locks, 0) << "over " << steps << " steps";
  // The run really went through the transport and its stop.
  EXPECT_TRUE(stopping_seen);
  EXPECT_GT(telemetry, 200);  // 20 Hz x 2 robots x ~6 s at least
  EXPECT_GE(events, 4);       // lift completed x 2, transport failed (cancel) x 2, progress
  EXPECT_TRUE(world.carCarried(0));
  EXPECT_EQ(exec[0]->state(), icart::sim::hw::AgentState::kHolding);
  EXPECT_EQ(exec[1]->state(), icart::sim::hw::AgentState::kHolding);
}
