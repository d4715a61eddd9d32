// icart-experiment: the paper's experiment (1 m along y in 20 s), in process.
#include "icart/experiment/config.hpp"
#include "icart/experiment/experiment.hpp"

#include "processes.hpp"

#include <CLI/CLI.hpp>
#include <filesystem>
#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{"Runs the iCART paper's transport experiment against the simulated rig and prints a JSON summary."};
  std::string mode = "on";
  std::string config_path;
  std::string out_dir;
  bool print_config = false;
  bool paper_sign = false;
  bool ideal_steering = false;
  app.add_option("--compensation", mode, "Friction compensation: off | on | improved")
      ->check(CLI::IsMember({"off", "on", "improved"}));
  app.add_flag("--paper-sign", paper_sign, "Use eq. 16 with the paper's printed sign (dx_df = 2 dx_f + dx_fr)");
  app.add_option("--config", config_path, "JSON configuration file (keys not given keep their defaults)");
  app.add_flag("--print-config", print_config, "Print the configuration in use and exit");
  app.add_option("--out", out_dir, "Directory for experiment.csv and experiment.svg");
  app.add_flag("--ideal-steering", ideal_steering, "Instant steering, as the paper assumes");
  bool processes = false;
  std::string run_dir;
  app.add_flag("--processes", processes,
               "Run through the real processes: icart-sim and two icart-agent in lockstep on loopback");
  app.add_option("--run-dir", run_dir, "--processes: keep the processes' config, logs and stderr in this directory");
  CLI11_PARSE(app, argc, argv);

  try {
    icart::experiment::ExperimentConfig cfg =
        config_path.empty() ? icart::experiment::defaultConfig() : icart::experiment::loadConfig(config_path);
    if (ideal_steering) cfg.rig.limits.max_steer_rate = 1e9;
    if (print_config) {
      std::cout << icart::experiment::toJson(cfg) << "\n";
      return 0;
    }
    const auto m = paper_sign ? icart::control::Compensation::kPaperSign : icart::control::parse_compensation(mode);
    icart::experiment::Result res;
    if (processes) {
      icart::experiment::processes::Options po;
      po.bin_dir = std::filesystem::read_symlink("/proc/self/exe").parent_path().string();
      po.work_dir = run_dir;
      res = icart::experiment::processes::run(cfg, m, po, !out_dir.empty());
    } else {
      res = icart::experiment::run(cfg, m, !out_dir.empty());
    }
    if (!out_dir.empty()) {
      std::filesystem::create_directories(out_dir);
      icart::experiment::writeCsv(out_dir + "/experiment.csv", res.log);
      icart::experiment::writeSvg(out_dir + "/experiment.svg", res.log,
                                  "iCART transport, compensation " + res.summary.mode);
    }
    std::cout << icart::experiment::summaryJson(res.summary) << std::endl;
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "icart-experiment: " << e.what() << "\n";
    return 2;
  }
}
