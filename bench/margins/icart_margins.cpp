// icart-margins: the pair's linearised loop at the garage's operating points
// (control/pair_loop.hpp) and its gain and phase margins, for the agent's
// own gains as a transport sets them (docs/control.md, "The linearised loop
// and its margins"). Every gain change shows here what it does to them.
#include "icart/control/pair_loop.hpp"
#include "icart/layout/layout.hpp"
#include "icart/robot_agent/config.hpp"
#include "icart/robot_agent/loop_margins.hpp"
#include "icart/sim/garage_world.hpp"

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace lp = icart::control::loop;
using nlohmann::ordered_json;

namespace {

struct Car {
  std::string name;
  double length, width, mass;
};

// The end-to-end tests' mix and the heaviest car the garages take.
const std::vector<Car> kCars = {{"kei", 3.4, 1.48, 800.0},
                                {"sedan", 4.7, 1.8, 1500.0},
                                {"suv", 5.0, 1.9, 2300.0},
                                {"max", 5.0, 1.9, 2500.0}};

struct Options {
  std::string garage = "garages/demo.json";
  bool by_mass = true;
  bool at_anchor = true;
  bool count_deflection = true;
  bool improved = false;
  double estimator_a = -1, estimator_b = -1;
  double caster_lag = icart::robot_agent::LoopAssumptions{}.caster_lag_s;
  double link_rate = -1;
  int latency_ticks = 1;
  double coupling_scale = 1.0;
};

/// Infinite margins (the loop never crosses) are null in the JSON.
ordered_json json_number(double v) { return std::isfinite(v) ? ordered_json(v) : ordered_json(nullptr); }
double number_of(const ordered_json& v) { return v.is_null() ? std::numeric_limits<double>::infinity() : v.get<double>(); }

ordered_json margins_json(const lp::LoopReport& r) {
  ordered_json j{{"stable", r.stable}, {"max_real_part", r.max_real_part}, {"min_damping", r.min_damping}};
  ordered_json at = ordered_json::object();
  for (const auto& m : r.margins) {
    at[std::string(lp::break_point_name(m.at))] = {
        {"gain_margin_db", json_number(m.gain_margin_db)},
        {"phase_crossover_hz", m.phase_crossover_hz},
        {"gain_reduction_margin_db", json_number(m.gain_reduction_margin_db)},
        {"phase_margin_deg", json_number(m.phase_margin_deg)},
        {"gain_crossover_hz", m.gain_crossover_hz},
        {"delay_margin_ms", json_number(1e3 * m.delay_margin_s)},
        {"open_loop_unstable_poles", m.open_loop_unstable_poles}};
  }
  j["margins"] = at;
  return j;
}

icart::robot_agent::TransportAxes axes_for(const Options& o, const icart::layout::Layout& L, const Car& car) {
  const auto cfg = icart::robot_agent::default_agent_config();
  icart::robot_agent::AgentParams agent = icart::robot_agent::agent_params(cfg);
  if (o.estimator_a > 0) agent.controller.estimator.a = o.estimator_a;
  if (o.estimator_b > 0) agent.controller.estimator.b = o.estimator_b;
  if (o.link_rate > 0) agent.link_rate = o.link_rate;
  agent.gains_follow_load = o.by_mass;
  agent.impedance_at_anchor = o.at_anchor;
  agent.count_deflection = o.count_deflection;
  const icart::layout::CarSpec spec = icart::layout::car_of_size(L.max_car, car.length, car.width, car.mass);
  icart::robot_agent::LoopAssumptions a;
  const icart::sim::CouplingParams coupling = icart::sim::GarageWorldOptions{}.coupling;
  a.coupling_stiffness = o.coupling_scale * coupling.stiffness;
  a.coupling_damping = o.coupling_scale * coupling.damping;
  a.caster_lag_s = o.caster_lag;
  a.link_latency_ticks = o.latency_ticks;
  a.improved = o.improved;
  return icart::robot_agent::transport_axes(agent, {car.length, car.width, car.mass}, icart::layout::dock_offset(L.robot, spec), a);
}

void print_table(const ordered_json& out) {
  std::printf("%-6s %-11s %-7s %8s  %-16s %8s %9s %8s\n", "car", "axis", "stable", "damping", "weakest at",
              "GM [dB]", "PM [deg]", "DM [ms]");
  for (const auto& row : out["points"]) {
    for (const char* axis : {"translation", "yaw"}) {
      const auto& r = row[axis];
      std::string weakest;
      const double inf = std::numeric_limits<double>::infinity();
      double pm = inf, gm = inf, dm = inf;
      for (const auto& [name, m] : r["margins"].items()) {
        if (number_of(m["phase_margin_deg"]) < pm) {
          pm = number_of(m["phase_margin_deg"]);
          weakest = name;
        }
        gm = std::min({gm, number_of(m["gain_margin_db"]), number_of(m["gain_reduction_margin_db"])});
        dm = std::min(dm, number_of(m["delay_margin_ms"]));
      }
      std::printf("%-6s %-11s %-7s %8.3f  %-16s %8.1f %9.1f %8.1f\n", row["car"].get<std::string>().c_str(), axis,
                  r["stable"].get<bool>() ? "yes" : "NO", r["min_damping"].get<double>(), weakest.c_str(), gm, pm, dm);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"The pair's linearised loop at the garage's operating points: closed-loop poles and margins."};
  Options o;
  std::string gains = "by-mass", at = "anchor", mode = "on";
  bool json = false, no_deflection = false;
  app.add_option("--garage", o.garage, "Garage file (robots and max car; default garages/demo.json)");
  app.add_option("--gains", gains, "by-mass (as transports scale them) or tuned")->check(CLI::IsMember({"by-mass", "tuned"}));
  app.add_option("--impedance-at", at, "anchor (the garage's) or centre (the paper's)")->check(CLI::IsMember({"anchor", "centre"}));
  app.add_option("--compensation", mode, "on or improved")->check(CLI::IsMember({"on", "improved"}));
  app.add_flag("--no-count-deflection", no_deflection, "The follower does not count its deflection in u");
  app.add_option("--estimator-a", o.estimator_a, "Estimator gain a (default: the agent's)");
  app.add_option("--estimator-b", o.estimator_b, "Estimator gain b (default: the agent's)");
  app.add_option("--caster-lag", o.caster_lag, "First-order lag standing for the steering-rate limit [s]")->check(CLI::NonNegativeNumber);
  app.add_option("--link-rate", o.link_rate, "dx_fr rate [Hz] (default: the agent's)");
  app.add_option("--latency-ticks", o.latency_ticks, "Link latency [control periods]")->check(CLI::NonNegativeNumber);
  app.add_option("--coupling-scale", o.coupling_scale, "Coupling stiffness and damping, times this")->check(CLI::PositiveNumber);
  app.add_flag("--json", json, "Print one JSON object");
  CLI11_PARSE(app, argc, argv);
  o.by_mass = gains == "by-mass";
  o.at_anchor = at == "anchor";
  o.improved = mode == "improved";
  o.count_deflection = !no_deflection;
  try {
    const auto L = icart::layout::load_layout(o.garage);
    ordered_json out{{"garage", o.garage},
                     {"gains", gains},
                     {"impedance_at", at},
                     {"compensation", mode},
                     {"count_deflection", o.count_deflection},
                     {"caster_lag_s", o.caster_lag},
                     {"latency_ticks", o.latency_ticks}};
    out["points"] = ordered_json::array();
    bool all_stable = true;
    for (const Car& car : kCars) {
      const auto a = axes_for(o, L, car);
      const lp::LoopReport t = lp::analyse(a.translation), y = lp::analyse(a.yaw);
      all_stable = all_stable && t.stable && y.stable;
      out["points"].push_back({{"car", car.name},
                               {"mass_kg", car.mass},
                               {"length_m", car.length},
                               {"width_m", car.width},
                               {"translation", margins_json(t)},
                               {"yaw", margins_json(y)}});
    }
    out["all_stable"] = all_stable;
    if (json)
      std::cout << out.dump(2) << std::endl;
    else
      print_table(out);
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "icart-margins: " << e.what() << std::endl;
    return 2;
  }
}
