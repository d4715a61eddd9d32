#pragma once
/// @file Brings up a whole simulated garage on 127.0.0.1 from a garage file:
/// a run directory with the DB, robot secrets and every process's output;
/// icart-server (`--plan-clock robots`, ports 0, printed ports parsed);
/// icart-sim --garage (lockstep by default); one icart-agent per robot of
/// the chosen pairs; and waits until every robot reports idle through the
/// API. It also has the hooks that tests and the demo need: the job API
/// (RestClient), the simulator's control channel (car poses, the collision
/// monitor), fault injection (signals, a server restart on the same DB and
/// ports, per-agent extra options such as --link-drop) and an orderly stop
/// of everything it started (the destructor, on exceptions too).
///
/// Children are started from the calling thread with PR_SET_PDEATHSIG, so
/// they die with the launcher even if it is SIGKILLed; call from a thread
/// that outlives the Garage (the main thread in practice).
#include "icart/launch/rest.hpp"

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace icart::launch {

/// A bring-up step failed (a process would not start, print its ports, or
/// report idle in time). The message names the process and its log file.
class LaunchError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The simulated robots' sensor errors, as a real garage's would have them:
/// wheel encoders reading 1 % long (a worn or mis-measured wheel) with 1 %
/// noise per reading, and a localiser's fixes at 10 Hz of 1 cm and
/// 0.2 degrees, 50 ms late (a lidar matched to the map). Passed to
/// icart-sim (--odometry-bias, --odometry-noise, --pose-fix-*).
struct SimSensors {
  double odometry_bias = 0.01;
  double odometry_noise = 0.01;
  double pose_fix_rate_hz = 10.0;
  double pose_fix_noise_m = 0.01;
  double pose_fix_noise_deg = 0.2;
  double pose_fix_latency_s = 0.05;
};
/// Exact sensors: no drift, no noise, no fixes (dead reckoning is exact).
SimSensors exact_sensors();

struct GarageOptions {
  std::string garage_file;              ///< icart-garage/1 JSON
  std::vector<std::string> pairs;       ///< pair ids to run agents for; empty: every pair
  std::string bin_dir;                  ///< icart-server, icart-sim, icart-agent; empty: $ICART_BIN_DIR, else this program's dir
  std::string run_dir;                  ///< empty: a fresh /tmp/icart-garage-XXXXXX
  bool remove_run_dir = false;          ///< delete the run dir (DB, logs) when the Garage goes
  bool lockstep = true;                 ///< icart-sim --clock lockstep (false: realtime)
  std::vector<std::string> server_args; ///< extra icart-server options
  std::vector<std::string> sim_args;    ///< extra icart-sim options (e.g. --car C1@IN1)
  SimSensors sensors;
  std::vector<std::string> agent_args;  ///< extra options for every agent
  std::map<std::string, std::vector<std::string>> robot_args;  ///< extra options per robot id
  std::string server_log_level = "info";
  std::chrono::milliseconds start_timeout{60000};  ///< each process's start, and all robots idle
};

/// A robot as the simulator sees it (true pose).
struct SimRobot {
  std::string id;
  double x = 0, y = 0, theta = 0;
  bool lifted = false, connected = false;
};
/// A car as the simulator sees it (true pose of its centre; theta along its length).
struct SimCar {
  std::string id;
  double x = 0, y = 0, theta = 0;
  bool carried = false;
};
/// One contact recorded by the simulator's FCL monitor.
struct SimContact {
  double t = 0;
  std::string a, b;
};
/// The simulator's `status` answer (or, with contacts, its final `end` report).
struct SimStatus {
  std::uint64_t tick = 0;
  double t = 0;                         ///< simulated seconds
  std::vector<SimRobot> robots;
  std::vector<SimCar> cars;
  int collisions = 0;                   ///< contacts recorded so far
  std::vector<SimContact> contacts;     ///< end report only
  /// The closest a robot came to the car it carried (m; < 0: none carried),
  /// when (simulated s), and which: the dock gap less what the couplings'
  /// deflection took of it.
  double min_carried_clearance_m = -1;
  double min_carried_clearance_t = 0;
  std::string min_carried_clearance_robot, min_carried_clearance_car;
  /// The car of that id, or null. Only on a status kept in a variable: the
  /// pointer is into `cars`, so on a temporary (g.sim_status().car(...)) it
  /// would dangle, and that does not compile.
  const SimCar* car(const std::string& id) const&;
  const SimCar* car(const std::string& id) const&& = delete;
};

class Child;

/// The ports icart-sim prints on its {"event":"listening"} line.
struct SimPorts {
  int port = 0;          ///< the robots' hardware protocol
  int control_port = 0;  ///< the NDJSON control channel
};
/// Waits for that line on the simulator's stdout; nullopt if it exits or
/// the timeout passes first, or the line lacks a port.
std::optional<SimPorts> wait_sim_listening(Child& sim, std::chrono::milliseconds timeout);

/// The processes a Garage runs, for fault injection.
enum class Proc { server, sim };

class Garage {
 public:
  /// Brings everything up; throws LaunchError (after stopping what it had
  /// started) if a step fails.
  explicit Garage(GarageOptions options);
  ~Garage();
  Garage(const Garage&) = delete;
  Garage& operator=(const Garage&) = delete;

  const std::string& run_dir() const noexcept;
  std::string db_path() const;
  const std::string& garage_file() const noexcept;
  int http_port() const noexcept;
  int tcp_port() const noexcept;
  int robots_port() const noexcept;
  int sim_port() const noexcept;
  int control_port() const noexcept;
  std::string dashboard_url() const;
  /// Tokens made at bring-up (roles operator, viewer, admin).
  const std::string& operator_token() const noexcept;
  const std::string& viewer_token() const noexcept;
  const std::string& admin_token() const noexcept;
  /// The robots that have an agent (the chosen pairs), and the pairs.
  const std::vector<std::string>& robots() const noexcept;
  const std::vector<std::string>& pairs() const noexcept;

  /// REST client on the server's HTTP port with the operator token.
  RestClient rest() const;

  // --- the simulator's control channel ---
  /// One raw command line (JSON) and its answer line; throws on I/O failure.
  std::string sim_command(const std::string& json_line) const;
  SimStatus sim_status() const;
  /// A car driven into a bay or slot ("IN1", "A03" or "x,y,heading_deg"),
  /// of this mass (0: the simulator assumes it from the size). Returns ""
  /// or the simulator's error.
  std::string place_car(const std::string& id, const std::string& at, double length_m, double width_m,
                        double mass_kg = 0) const;
  std::string remove_car(const std::string& id) const;
  /// A car arrives: driven into the bay (place_car), then its park submitted
  /// through the REST API (operator token). The server's answer; if the
  /// simulator refused the car, nothing is submitted and the answer has
  /// status 0, error_code "place_car" and the simulator's error as body.
  /// The park declares mass_kg (0: none; the server assumes the same mass
  /// from the size).
  Submitted arrive_and_park(const std::string& plate, const std::string& bay, double length_m, double width_m,
                            double mass_kg = 0) const;

  // --- waiting ---
  /// Until every agent's robot reports `idle` through the API; false on timeout.
  bool wait_robots_idle(std::chrono::milliseconds timeout) const;
  bool wait_robots_idle(const std::vector<std::string>& ids, std::chrono::milliseconds timeout) const;

  // --- fault injection ---
  void signal(Proc p, int sig);
  void signal_agent(const std::string& robot, int sig);
  bool alive(Proc p);
  bool agent_alive(const std::string& robot);
  /// Waits for the process to exit; its status (128 + signal if killed), -1 on timeout.
  int wait_exit(Proc p, std::chrono::milliseconds timeout);
  int wait_agent_exit(const std::string& robot, std::chrono::milliseconds timeout);
  /// Starts icart-server again on the same DB and the same three ports (the
  /// old one must have exited; a killed one is reaped first).
  void restart_server();
  /// Stops (SIGTERM, then SIGKILL) the robot's agent if it runs, and starts
  /// it again with the given extra options (in addition to the usual ones);
  /// waits until it printed `configured`.
  void restart_agent(const std::string& robot, const std::vector<std::string>& extra = {});
  /// The lines an agent printed on stdout so far (JSON events).
  std::vector<std::string> agent_lines(const std::string& robot) const;
  /// The lines the server (its log) or the simulator (status lines, after
  /// its exit the end report) printed on stdout so far.
  std::vector<std::string> lines(Proc p) const;

  /// Orderly stop: the simulator first (SIGTERM: it prints its end report,
  /// whose contacts this returns, and the agents see the hardware end),
  /// then the agents, then the server (SIGTERM, it keeps every acknowledged
  /// job). Idempotent; the destructor calls it.
  SimStatus stop();
  /// The simulator's end report once stop() ran (empty before).
  const std::optional<SimStatus>& final_report() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Asks pred every `every` until it says true (then true) or the timeout
/// passes (then its answer asked once more): a hang guard for tests and
/// tools that wait on a garage, not a measure of time.
bool wait_until(const std::function<bool()>& pred, std::chrono::milliseconds timeout,
                std::chrono::milliseconds every = std::chrono::milliseconds(50));

/// Parses a simulator status/end JSON line; throws std::runtime_error if it is not one.
SimStatus parse_sim_status(const std::string& json_line);

}  // namespace icart::launch
