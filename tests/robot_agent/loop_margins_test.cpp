// The agent's gains, as a transport scales them to its car, keep the pair's
// linearised loop (robot_agent/loop_margins.hpp) stable with classical
// margins at every car the garage takes, on the garage's robots and
// couplings, with the link's latency and loss the transport envelope runs.
#include "icart/layout/layout.hpp"
#include "icart/robot_agent/config.hpp"
#include "icart/robot_agent/loop_margins.hpp"
#include "icart/sim/garage_world.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

namespace ra = icart::robot_agent;
namespace lp = icart::control::loop;

namespace {

// Classical robustness requirements on every opened loop:
// - gain: the loop gain may double (a mass, a stiffness or a sensor scale
//   off by a factor of 2) before it oscillates: 20 log10(2) = 6 dB;
// - phase: at least 30 degrees, so a crossover's closed-loop damping ratio
//   is about PM / 100 = 0.3 or more (an overshoot of about 35 % at most).
// The gain may also halve (a conditionally stable loop's other side).
constexpr double kMinGainMarginDb = 6.0;
constexpr double kMinPhaseMarginDeg = 30.0;
// Delay: the envelope's worst link (icart-bench-transport): 3 ticks of
// latency and, at 10 % loss, a lost datagram holding the last dx_fr one more
// link period (20 ms at 50 Hz) on top of the latency and hold in the model.
constexpr double kMinLinkDelayMarginS = 0.020 + 3e-3;

struct Car {
  const char* name;
  double length, width, mass;
};
// The end-to-end tests' mix and the heaviest car the sample garages take.
constexpr Car kCars[] = {{"kei", 3.4, 1.48, 800.0}, {"sedan", 4.7, 1.8, 1500.0}, {"suv", 5.0, 1.9, 2300.0},
                         {"max", 5.0, 1.9, 2500.0}};

std::string source_dir() {
  const char* s = std::getenv("ICART_SOURCE_DIR");
  return s ? s : ".";
}

void expect_margins(const lp::LoopReport& r, const std::string& what) {
  EXPECT_TRUE(r.stable) << what << ": the closed loop has a pole at Re " << r.max_real_part;
  for (const auto& m : r.margins) {
    const std::string at = what + " at " + std::string(lp::break_point_name(m.at));
    EXPECT_GE(m.gain_margin_db, kMinGainMarginDb) << at;
    EXPECT_GE(m.gain_reduction_margin_db, kMinGainMarginDb) << at;
    EXPECT_GE(m.phase_margin_deg, kMinPhaseMarginDeg) << at;
    if (m.at == lp::BreakPoint::kLink) {
      EXPECT_GE(m.delay_margin_s, kMinLinkDelayMarginS) << at;
    }
  }
}

}  // namespace

TEST(LoopMargins, EveryCarTheGarageTakesHasClassicalMargins) {
  const auto layout = icart::layout::load_layout(source_dir() + "/garages/demo.json");
  const ra::AgentParams agent = ra::agent_params(ra::default_agent_config());
  ra::LoopAssumptions a;
  const auto coupling = icart::sim::GarageWorldOptions{}.coupling;
  a.coupling_stiffness = coupling.stiffness;
  a.coupling_damping = coupling.damping;
  for (const bool improved : {false, true}) {
    a.improved = improved;
    for (const Car& car : kCars) {
      const auto spec = icart::layout::car_of_size(layout.max_car, car.length, car.width, car.mass);
      const auto axes = ra::transport_axes(agent, {car.length, car.width, car.mass},
                                           icart::layout::dock_offset(layout.robot, spec), a);
      const std::string what = std::string(car.name) + (improved ? " (improved)" : " (on)");
      expect_margins(lp::analyse(axes.translation), what + " translation");
      expect_margins(lp::analyse(axes.yaw), what + " yaw");
    }
  }
}
