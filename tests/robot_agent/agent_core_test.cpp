// The agent's control core: state machine, stop causes, link handling, and
// a step that never allocates.
#include "icart/robot_agent/agent.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

namespace {
std::atomic<long> g_allocs{0};
std::atomic<bool> g_counting{false};
}  // namespace

void* operator new(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

using namespace icart::robot_agent;
using icart::control::Vec3;

namespace {

AgentParams params(Role role, double max_tracking_error = 0.3, double partner_wait = 0.0) {
  AgentParams p;
  p.partner_wait = partner_wait;
  p.safety.max_tracking_error = max_tracking_error;
  p.role = role;
  p.controller.impedance.M = Vec3(40, 40, 10).asDiagonal();
  p.controller.impedance.D = Vec3(566, 566, 200).asDiagonal();
  p.controller.impedance.K = Vec3(2000, 2000, 1000).asDiagonal();
  p.controller.dt = 1e-3;
  p.base_in_car = role == Role::kLeader ? Vec3(0, 0.8, 0) : Vec3(0, -0.8, 0);
  return p;
}

struct Fixture {
  // The fixture's robot does not move (its encoders read zero), so its
  // tracking error grows: tests that run into the move lift that limit.
  explicit Fixture(Role role, double max_tracking_error = 0.3, double partner_wait = 0.0)
      : move(Vec3::Zero(), Vec3(0, 1, 0), 20.0, 1.0),
        ref(move),
        core(params(role, max_tracking_error, partner_wait), params(role).base_in_car,
             role == Role::kLeader ? &ref : nullptr) {}
  TickOutput tick(std::uint64_t k, const Vec3& wrench = Vec3::Zero()) {
    in.sensor.tick = k;
    in.sensor.t = static_cast<double>(k) * 1e-3;
    in.sensor.wrench = wrench;
    const TickOutput out = core.step(in);
    in.n_link = 0;
    return out;
  }
  void deliver(const LinkMessage& m) { in.link[static_cast<std::size_t>(in.n_link++)] = m; }
  icart::control::QuinticMove move;
  QuinticReference ref;
  AgentCore core;
  TickInput in;
};

}  // namespace

TEST(AgentCore, LeaderRequiresAReference) {
  EXPECT_THROW(AgentCore(params(Role::kLeader), Vec3::Zero(), nullptr), std::invalid_argument);
  AgentParams p = params(Role::kFollower);
  p.safety.link_timeout = 0;
  EXPECT_THROW(AgentCore(p, Vec3::Zero(), nullptr), std::invalid_argument);
}

TEST(AgentCore, LeaderSendsDxFrAtTheLinkRateWithRisingSequenceNumbers) {
  Fixture f(Role::kLeader);
  std::uint32_t last_seq = 0;
  int sent = 0;
  for (std::uint64_t k = 0; k < 200; ++k) {
    LinkMessage hb;
    hb.kind = LinkKind::kHeartbeat;
    hb.seq = static_cast<std::uint32_t>(k + 1);
    hb.tick = k;
    f.deliver(hb);
    const auto out = f.tick(k);
    if (out.send_link) {
      EXPECT_EQ(k % 20, 0u);
      EXPECT_EQ(out.link.kind, LinkKind::kDxFr);
      EXPECT_GT(out.link.seq, last_seq);
      last_seq = out.link.seq;
      ++sent;
    }
  }
  EXPECT_EQ(sent, 10);
  EXPECT_EQ(f.core.state(), AgentState::kRunning);
}

TEST(AgentCore, FollowerHoldsTheLastDxFrAfterItsLatencyAndIgnoresOldOnes) {
  Fixture f(Role::kFollower);
  LinkMessage m;
  m.kind = LinkKind::kDxFr;
  m.seq = 5;
  m.tick = 0;
  m.dx_fr = Vec3(0.01, 0.02, 0.0);
  f.deliver(m);
  f.tick(0);
  EXPECT_EQ(f.core.heldDxFr(), Vec3::Zero());  // stamped 0, latency 1: due at tick 1
  f.tick(1);
  EXPECT_EQ(f.core.heldDxFr(), m.dx_fr);
  LinkMessage old = m;
  old.seq = 4;
  old.tick = 1;
  old.dx_fr = Vec3(9, 9, 9);
  f.deliver(old);
  f.tick(2);
  f.tick(3);
  EXPECT_EQ(f.core.heldDxFr(), m.dx_fr);  // an older sequence number never replaces a newer one
}

TEST(AgentCore, FollowerStopsSafelyWhenTheLinkFallsSilent) {
  Fixture f(Role::kFollower);
  std::uint64_t k = 0;
  for (; k < 1000 && f.core.state() == AgentState::kRunning; ++k) f.tick(k);
  EXPECT_EQ(f.core.cause(), StopCause::kLinkLost);
  EXPECT_EQ(f.core.stopTick(), 201u);  // silent for more than 200 ms
  for (int i = 0; i < 2000; ++i) {
    const auto out = f.tick(k++);
    EXPECT_EQ(out.command.lift, icart::hw::Lift::kKeep);  // the car stays lifted
    if (out.send_link) {
      EXPECT_EQ(out.link.cause, StopCause::kLinkLost);  // and the partner is told
    }
  }
  EXPECT_EQ(f.core.state(), AgentState::kHolding);
}

// A garage transport's two steps reach the robots separately: with a
// partner wait, the leader's reference waits at its start until it first
// hears the follower, and the link timeout applies only from then on.
TEST(AgentCore, WithAPartnerWaitTheLeaderWaitsForItsFollowerBeforeItsReferenceMoves) {
  Fixture f(Role::kLeader, 0.3, 5.0);
  std::uint64_t k = 0;
  for (; k < 1500; ++k) f.tick(k);  // 1.5 s unheard: longer than the 0.2 s link timeout
  EXPECT_EQ(f.core.state(), AgentState::kRunning);
  EXPECT_FALSE(f.core.partnerHeard());
  EXPECT_NEAR(f.core.referenceWait(), 1.5, 1e-9);
  EXPECT_LT(f.core.leaderState().reference.norm(), 1e-12);  // still at its start (it moves from t = 1 s)
  LinkMessage hb;
  hb.kind = LinkKind::kHeartbeat;
  hb.seq = 1;
  hb.tick = k;
  f.deliver(hb);
  f.tick(k++);
  EXPECT_TRUE(f.core.partnerHeard());
  const double waited = f.core.referenceWait();
  for (; k < 5000 && f.core.state() == AgentState::kRunning; ++k) f.tick(k);
  EXPECT_EQ(f.core.referenceWait(), waited);  // heard once: the reference runs on
  EXPECT_EQ(f.core.cause(), StopCause::kLinkLost);
  EXPECT_EQ(f.core.stopTick(), 1500u + 201u);  // and silence is judged by link_timeout again
}

TEST(AgentCore, WithAPartnerWaitAPartnerNeverHeardStopsTheTransportAfterTheWait) {
  Fixture f(Role::kFollower, 0.3, 0.5);
  std::uint64_t k = 0;
  for (; k < 2000 && f.core.state() == AgentState::kRunning; ++k) f.tick(k);
  EXPECT_EQ(f.core.cause(), StopCause::kLinkLost);
  EXPECT_EQ(f.core.stopTick(), 501u);
  EXPECT_EQ(f.core.referenceWait(), 0.0);  // a follower has no reference
  AgentParams bad = params(Role::kFollower);
  bad.partner_wait = -1.0;
  EXPECT_THROW(AgentCore(bad, Vec3::Zero(), nullptr), std::invalid_argument);
}

TEST(AgentCore, EachTriggerStopsWithItsCause) {
  {
    Fixture f(Role::kFollower);
    f.in.cancel = true;
    const auto out = f.tick(0);
    EXPECT_TRUE(out.stopped_now);
    EXPECT_EQ(f.core.cause(), StopCause::kCancel);
  }
  {
    Fixture f(Role::kFollower);
    f.in.server_lost = true;
    f.tick(0);
    EXPECT_EQ(f.core.cause(), StopCause::kServerLost);
  }
  {
    Fixture f(Role::kFollower);
    f.tick(0, Vec3(0, 2500, 0));
    EXPECT_EQ(f.core.cause(), StopCause::kForceLimit);
  }
  {
    Fixture f(Role::kLeader);
    LinkMessage hb;
    hb.kind = LinkKind::kHeartbeat;
    hb.seq = 1;
    hb.cause = StopCause::kLinkLost;
    f.deliver(hb);
    f.tick(0);
    EXPECT_EQ(f.core.cause(), StopCause::kPeerStopped);
    EXPECT_EQ(f.core.peerCause(), StopCause::kLinkLost);
  }
  {
    // A steady push walks the follower's compliance far from the car: tracking limit.
    AgentParams p = params(Role::kFollower);
    p.safety.max_tracking_error = 0.01;
    AgentCore core(p, p.base_in_car, nullptr);
    TickInput in;
    for (std::uint64_t k = 0; k < 2000 && core.state() == AgentState::kRunning; ++k) {
      in.sensor.tick = k;
      in.sensor.wrench = Vec3(0, 300, 0);
      LinkMessage m;
      m.kind = LinkKind::kDxFr;
      m.seq = static_cast<std::uint32_t>(k + 1);
      m.tick = k;
      in.link[0] = m;
      in.n_link = 1;
      (void)core.step(in);
    }
    EXPECT_EQ(core.cause(), StopCause::kTrackingLimit);
  }
}

TEST(AgentCore, StopDeceleratesAtTheBoundedRate) {
  Fixture f(Role::kLeader, 100.0);
  std::uint64_t k = 0;
  auto beat = [&] {
    LinkMessage hb;
    hb.kind = LinkKind::kHeartbeat;
    hb.seq = static_cast<std::uint32_t>(k + 1);
    f.deliver(hb);
  };
  for (; k < 11000; ++k) {  // into the move (reference speed ~ 0.09 m/s at mid-move)
    beat();
    f.tick(k);
  }
  f.in.cancel = true;
  beat();
  f.tick(k++);
  ASSERT_EQ(f.core.state(), AgentState::kStopping);
  int stopping = 0;
  while (f.core.state() == AgentState::kStopping && stopping < 10000) {
    beat();
    f.tick(k++);
    ++stopping;
  }
  EXPECT_EQ(f.core.state(), AgentState::kHolding);
  // v <= ~0.1 m/s at 0.5 m/s^2 stops within ~200 ms.
  EXPECT_LT(stopping, 300);
}

TEST(AgentCore, StepNeverAllocates) {
  Fixture f(Role::kLeader);
  for (std::uint64_t k = 0; k < 100; ++k) f.tick(k);  // warm up
  g_allocs = 0;
  g_counting = true;
  for (std::uint64_t k = 100; k < 5000; ++k) {
    LinkMessage hb;
    hb.kind = LinkKind::kHeartbeat;
    hb.seq = static_cast<std::uint32_t>(k);
    f.deliver(hb);
    (void)f.tick(k, Vec3(1.0, 2.0, 0.1));
  }
  f.in.cancel = true;
  for (std::uint64_t k = 5000; k < 6000; ++k) (void)f.tick(k);
  g_counting = false;
  EXPECT_EQ(g_allocs.load(), 0);
}
