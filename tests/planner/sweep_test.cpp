// Every slot of both sample garages, with every pair (demo) or the pairs in turn (large),
// parked into from the robots' homes at occupancy 0 and at a mid occupancy: every job must
// be found. Free slots make planning easier, not harder (issue 3: on the demo garage at
// occupancy 0, pair P2 found no return into its home pocket for A01..A03, because the
// search flooded the empty slot row and gave up; see docs/planner.md).
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <random>
#include <string>

#include "icart/planner/planner.hpp"

using namespace icart;
using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

namespace {

layout::Layout load(const char* name) {
  const char* d = std::getenv("ICART_SOURCE_DIR");
  return layout::load_layout(std::string(d ? d : ".") + "/garages/" + name);
}

// Plans a park into (or a retrieve from) every slot; `every_pair`: each slot with each pair,
// else the pairs in turn. The other slots hold a largest car with probability `occupancy`
// (drawn per job); the entry (exit) bays are taken in turn.
void sweep(const char* garage, planner::JobKind kind, double occupancy, bool every_pair, unsigned seed) {
  const bool park = kind == planner::JobKind::Park;
  const layout::Layout L = load(garage);
  planner::Planner P(L);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<const layout::Bay*> entries;
  for (const auto& b : L.bays)
    if (b.kind != (park ? layout::Bay::Kind::Exit : layout::Bay::Kind::Entry)) entries.push_back(&b);
  ASSERT_FALSE(entries.empty());
  std::vector<bool> parked(L.slots.size(), false);
  int jobs = 0, found = 0;
  for (std::size_t si = 0; si < L.slots.size(); ++si) {
    for (std::size_t pi = 0; pi < L.pairs.size(); ++pi) {
      if (!every_pair && pi != si % L.pairs.size()) continue;
      for (std::size_t k = 0; k < L.slots.size(); ++k) {
        const bool want = k == si ? !park : u(rng) < occupancy;
        if (want != parked[k]) {
          if (want) P.park_car(L.slots[k].id, L.max_car);
          else P.remove_car(L.slots[k].id);
          parked[k] = want;
        }
      }
      const auto& pair = L.pairs[pi];
      planner::JobRequest req;
      req.job_id = "sweep";
      req.kind = kind;
      req.slot_id = L.slots[si].id;
      req.bay_id = entries[static_cast<std::size_t>(jobs) % entries.size()]->id;
      req.car = L.max_car;
      for (int i = 0; i < 2; ++i) {
        const auto h = L.home_of(pair.robots[i]);
        req.robots[static_cast<std::size_t>(i)] = {pair.robots[i], h, h};
      }
      for (const auto& other : L.pairs)
        if (other.id != pair.id)
          for (const auto& r : other.robots) req.standing_robots.push_back(L.home_of(r));
      req.deadline = Clock::now() + 5s;
      planner::ReservationTable table;
      const auto plan = P.plan_job(req, table);
      ++jobs;
      found += plan.found();
      EXPECT_TRUE(plan.found()) << garage << " occupancy " << occupancy << (park ? ": park into " : ": retrieve from ")
                                << req.slot_id << (park ? " from " : " to ") << req.bay_id << " with " << pair.id << ": " << planner::to_string(plan.status)
                                << " in " << planner::to_string(plan.failed_part) << " (" << plan.failed_robot
                                << "): " << plan.message;
      if (plan.found()) {
        EXPECT_EQ(plan.segments.size(), 5u);
        EXPECT_FALSE(table.commit(plan.reservations).has_value());
      }
    }
  }
  EXPECT_EQ(found, jobs);
  std::printf("%s %s, occupancy %.2f: %d/%d jobs found\n", garage, park ? "park" : "retrieve", occupancy, found, jobs);
}

}  // namespace

using planner::JobKind;
TEST(PlanSweep, DemoEverySlotEveryPairEmptyGarage) {
  sweep("demo.json", JobKind::Park, 0.0, true, 1);
  sweep("demo.json", JobKind::Retrieve, 0.0, true, 5);
}
TEST(PlanSweep, DemoEverySlotEveryPairHalfFull) {
  sweep("demo.json", JobKind::Park, 0.5, true, 2);
  sweep("demo.json", JobKind::Retrieve, 0.5, true, 6);
}
TEST(PlanSweep, LargeEverySlotEmptyGarage) { sweep("large.json", JobKind::Park, 0.0, false, 3); }
TEST(PlanSweep, LargeEverySlotHalfFull) { sweep("large.json", JobKind::Park, 0.5, false, 4); }
TEST(PlanSweep, LargeEverySlotRetrieve) { sweep("large.json", JobKind::Retrieve, 0.5, false, 7); }
