// The agent's control loop body is real-time safe: GarageExecutor::step of
// both robots of a pair through a lift, a transport (the paper's
// controllers, the partner link's send, the telemetry push, progress
// events), a cancel with its paced stop along the path, and the hold, does
// no heap allocation and takes no mutex. The same counting technique as
// tests/control/realtime_test.cpp (malloc/calloc/realloc and
// pthread_mutex_lock replaced in this binary), armed only around the
// executors' steps: the simulated garage around them may allocate.
#include "pair_rig.hpp"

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
using icart::robot_agent::test::CarArc;
using icart::robot_agent::test::PairRig;

namespace {
long g_steps = 0, g_step_allocs = 0, g_step_locks = 0;
void aroundStep(bool begin) {
  if (begin) {
    g_allocs = 0;
    g_locks = 0;
    g_armed = true;
    return;
  }
  g_armed = false;
  g_step_allocs += g_allocs;
  g_step_locks += g_locks;
  ++g_steps;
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
  const CarArc path;
  PairRig rig(path.at(0));
  rig.submit(0, StepKind::kLift, {}, -1, "1:lift");
  rig.submit(1, StepKind::kLift, {}, -1, "1:lift");
  rig.submit(0, StepKind::kTransport, path.samples(), 3.0, "1:transport");
  rig.submit(1, StepKind::kTransport, {}, 3.0, "1:transport");
  rig.around_step = aroundStep;
  long telemetry = 0, events = 0;
  bool stopping_seen = false;
  while (rig.tick < 20000) {
    const bool cancel = rig.tick == 9000;  // 6 s into the transport
    const auto c = rig.step({cancel, false});
    for (const auto& x : c) stopping_seen |= x.state == icart::sim::hw::AgentState::kStopping;
    // The I/O thread's side, outside the guard.
    TelemetryPoint tp;
    StepEvent e;
    for (auto& x : rig.exec) {
      while (x->popTelemetry(tp)) ++telemetry;
      while (x->popEvent(e)) ++events;
    }
  }
  EXPECT_EQ(g_step_allocs, 0) << "over " << g_steps << " steps";
  EXPECT_EQ(g_step_locks, 0) << "over " << g_steps << " steps";
  EXPECT_EQ(g_steps, 40000);
  // The run really went through the transport and its stop.
  EXPECT_TRUE(stopping_seen);
  EXPECT_GT(telemetry, 200);  // 20 Hz x 2 robots x ~6 s at least
  EXPECT_GE(events, 4);       // lift completed x 2, transport failed (cancel) x 2, progress
  EXPECT_TRUE(rig.world->carCarried(0));
  EXPECT_EQ(rig.exec[0]->state(), icart::sim::hw::AgentState::kHolding);
  EXPECT_EQ(rig.exec[1]->state(), icart::sim::hw::AgentState::kHolding);
}
