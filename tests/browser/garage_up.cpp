// icart-browser-garage: brings up the demo garage for the browser test with
// the launcher (icart::launch::Garage: icart-server --plan-clock robots,
// icart-sim --garage lockstep, one icart-agent per robot, all idle), prints
// one JSON line with the ports and tokens, and keeps it running until its
// standard input closes (the test ended, or died) or SIGTERM/SIGINT. Then it
// stops everything in order and prints the simulator's end report (contacts).
#include "icart/launch/garage.hpp"

#include <nlohmann/json.hpp>
#include <poll.h>
#include <unistd.h>

#include <csignal>
#include <cstdlib>
#include <iostream>

namespace {
volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }
}  // namespace

int main(int argc, char** argv) {
  using nlohmann::json;
  if (argc < 2) {
    std::cerr << "usage: icart-browser-garage GARAGE_FILE [--car ID@BAY ...]\n";
    return 2;
  }
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  try {
    icart::launch::GarageOptions o;
    o.garage_file = argv[1];
    for (int i = 2; i < argc; ++i) o.sim_args.emplace_back(argv[i]);
    o.remove_run_dir = std::getenv("ICART_KEEP_RUN_DIR") == nullptr;
    icart::launch::Garage g(o);
    std::cout << json{{"event", "ready"},
                      {"url", g.dashboard_url()},
                      {"http", g.http_port()},
                      {"tcp", g.tcp_port()},
                      {"operator_token", g.operator_token()},
                      {"viewer_token", g.viewer_token()},
                      {"robots", g.robots()},
                      {"run_dir", g.run_dir()}}
                     .dump()
              << std::endl;
    char buf[256];
    while (!g_stop) {
      pollfd p{0, POLLIN, 0};
      const int r = ::poll(&p, 1, 200);
      if (r > 0 && ::read(0, buf, sizeof buf) <= 0) break;  // stdin closed
    }
    const auto end = g.stop();
    std::cout << json{{"event", "end"}, {"collisions", end.collisions}, {"t", end.t}}.dump() << std::endl;
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "icart-browser-garage: " << e.what() << std::endl;
    return 1;
  }
}
