// The agent's control loop body is real-time safe: GarageExecutor::step of
// both robots of a pair through a lift, a transport (the paper's
// controllers, the partner link's send, the telemetry push, progress
// events), a cancel with its paced stop along the path, and the hold, does
// no heap allocation and takes no mutex. The same counting technique as
// tests/control/realtime_test.cpp (malloc/calloc/realloc and
// pthread_mutex_lock replaced in this binary, tests/common/rt_counters.hpp),
// armed only around the executors' steps: the simulated garage around them
// may allocate.
#include "../common/rt_counters.hpp"
#include "pair_rig.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <string_view>
#include <utility>

namespace rt = icart::test::rt;

using namespace icart::robot_agent;
using icart::robot_agent::test::CarArc;
using icart::robot_agent::test::PairRig;

namespace {
long g_steps = 0, g_step_allocs = 0, g_step_locks = 0;
void aroundStep(bool begin) {
  if (begin) {
    rt::arm();
    return;
  }
  rt::disarm();
  g_step_allocs += rt::allocs;
  g_step_locks += rt::locks;
  ++g_steps;
}
}  // namespace

TEST(AgentRealTime, TheCountersSeeAllocationsAndLocks) {
  ASSERT_NE(rt::realLock(), nullptr);
  const auto c = rt::countAVectorAndAMutex();
  EXPECT_GE(c.allocs, 1);
  EXPECT_GE(c.locks, 1);
}

TEST(AgentRealTime, GarageExecutorStepsThroughATransportAndItsPacedStopNeverAllocateOrLock) {
  static_assert(noexcept(std::declval<GarageExecutor&>().step(std::declval<const TickInput&>(),
                                                                std::declval<PartnerLink&>())));
  const CarArc path;
  // The follower docked 1 cm and 0.3 deg off, so that the lift's give-way
  // (the base moving along the coupling's force) runs in the guarded steps.
  PairRig rig(path.at(0), 0.0, 1, Vec3(0.01, -0.005, 0.005));
  rig.submit(0, StepKind::kLift, {}, -1, "1:lift");
  rig.submit(1, StepKind::kLift, {}, -1, "1:lift");
  rig.submit(0, StepKind::kTransport, path.samples(), 3.0, "1:transport");
  rig.submit(1, StepKind::kTransport, {}, 3.0, "1:transport");
  rig.around_step = aroundStep;
  long telemetry = 0, events = 0;
  bool stopping_seen = false;
  double lift_peak = 0, lift_end = 0;  // the follower's coupling force while lifted
  double lifted_at = -1, lift_done = -1;
  while (rig.tick < 20000) {
    const bool cancel = rig.tick == 9000;  // 6 s into the transport
    if (rig.t() < 3.0 && rig.world->lifted(1)) {  // lifted, before the transport's start
      if (lifted_at < 0) lifted_at = rig.t();
      const double f = rig.world->sensorWrench(1).head<2>().norm();
      lift_peak = std::max(lift_peak, f);
      lift_end = f;
    }
    const auto c = rig.step({cancel, false});
    for (const auto& x : c) stopping_seen |= x.state == icart::robot_agent::AgentState::kStopping;
    // The I/O thread's side, outside the guard.
    TelemetryPoint tp;
    StepEvent e;
    for (auto& x : rig.exec) {
      while (x->popTelemetry(tp)) ++telemetry;
      while (x->popEvent(e)) {
        ++events;
        if (&x == &rig.exec[1] && e.kind == StepEvent::kCompleted && std::string_view(e.step_id.data()) == "1:lift")
          lift_done = e.t;
      }
    }
  }
  EXPECT_EQ(g_step_allocs, 0) << "over " << g_steps << " steps";
  EXPECT_EQ(g_step_locks, 0) << "over " << g_steps << " steps";
  EXPECT_EQ(g_steps, 40000);
  // The run really went through the transport and its stop.
  EXPECT_TRUE(stopping_seen);
  // The give-way ran in the guarded steps: the docking error loaded the
  // follower's coupling (about 190 N against a 1,510 kg car that stiction
  // holds), its lift went on after the lifter took hold (here to its 1.5 s
  // limit), and the force came down (to about 20 N: the casters turn after
  // the force before the base can follow it).
  EXPECT_GT(lift_peak, 30.0) << "the docking error did not load the coupling";
  EXPECT_GT(lift_done - lifted_at, 0.2) << "the lift ended without giving way";
  EXPECT_LT(lift_end, 0.5 * lift_peak) << "the give-way did not unload the coupling";
  EXPECT_GT(telemetry, 200);  // 20 Hz x 2 robots x ~6 s at least
  EXPECT_GE(events, 4);       // lift completed x 2, transport failed (cancel) x 2, progress
  EXPECT_TRUE(rig.world->carCarried(0));
  EXPECT_EQ(rig.exec[0]->state(), icart::robot_agent::AgentState::kHolding);
  EXPECT_EQ(rig.exec[1]->state(), icart::robot_agent::AgentState::kHolding);
}
