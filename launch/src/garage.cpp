#include "icart/launch/garage.hpp"

#include "icart/launch/child.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

namespace icart::launch {

SimSensors exact_sensors() { return {0.0, 0.0, 0.0, 0.0, 0.0, 0.0}; }

namespace fs = std::filesystem;
using nlohmann::json;
using namespace std::chrono_literals;

const SimCar* SimStatus::car(const std::string& id) const& {
  for (const auto& c : cars)
    if (c.id == id) return &c;
  return nullptr;
}

SimStatus parse_sim_status(const std::string& line) {
  const json j = json::parse(line, nullptr, false);
  if (!j.is_object() || !j.contains("tick") || !j.contains("robots") || !j.contains("cars"))
    throw std::runtime_error("not a simulator status: " + line.substr(0, 200));
  SimStatus s;
  s.tick = j["tick"].get<std::uint64_t>();
  s.t = j.value("t", 0.0);
  for (const auto& r : j["robots"]) {
    SimRobot x;
    x.id = r.value("id", "");
    x.x = r["pose"][0];
    x.y = r["pose"][1];
    x.theta = r["pose"][2];
    x.lifted = r.value("lifted", false);
    x.connected = r.value("connected", false);
    s.robots.push_back(x);
  }
  for (const auto& c : j["cars"]) {
    SimCar x;
    x.id = c.value("id", "");
    x.x = c["pose"][0];
    x.y = c["pose"][1];
    x.theta = c["pose"][2];
    x.carried = c.value("carried", false);
    s.cars.push_back(x);
  }
  s.collisions = j.value("collisions", 0);
  if (j.contains("contacts"))
    for (const auto& c : j["contacts"]) s.contacts.push_back({c.value("t", 0.0), c.value("a", ""), c.value("b", "")});
  if (j.contains("min_carried_clearance")) {
    const auto& c = j["min_carried_clearance"];
    s.min_carried_clearance_m = c.value("m", -1.0);
    s.min_carried_clearance_t = c.value("t", 0.0);
    s.min_carried_clearance_robot = c.value("robot", "");
    s.min_carried_clearance_car = c.value("car", "");
  }
  return s;
}

bool wait_until(const std::function<bool()>& pred, std::chrono::milliseconds timeout, std::chrono::milliseconds every) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (pred()) return true;
    std::this_thread::sleep_for(every);
  }
  return pred();
}

std::optional<SimPorts> wait_sim_listening(Child& sim, std::chrono::milliseconds timeout) {
  std::string line;
  if (!sim.wait_line([](const std::string& l) { return l.find("\"listening\"") != std::string::npos; }, timeout, line))
    return std::nullopt;
  const json j = json::parse(line, nullptr, false);
  if (!j.is_object() || !j.contains("port") || !j.contains("control_port")) return std::nullopt;
  return SimPorts{j["port"].get<int>(), j["control_port"].get<int>()};
}

namespace {

std::string self_dir() {
  std::error_code ec;
  const auto p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(".") : p.parent_path().string();
}

int port_after(const std::string& line, const std::string& key) {
  const auto p = line.find(key);
  if (p == std::string::npos) return 0;
  return std::atoi(line.c_str() + p + key.size());
}

}  // namespace

struct Garage::Impl {
  GarageOptions opt;
  std::string run_dir, bin;
  std::string op_token, viewer_token, admin_token;
  std::vector<std::string> robots, pairs;
  int http = 0, tcp = 0, robot_port = 0, sim_port = 0, control = 0;
  Child server, sim;
  std::map<std::string, Child> agents;
  std::map<std::string, int> starts;  // per process name: how often started (log file suffix)
  std::optional<SimStatus> final_report;
  bool stopped = false;

  std::string path(const std::string& f) const { return (fs::path(run_dir) / f).string(); }
  std::string exe(const std::string& n) const { return (fs::path(bin) / n).string(); }

  Child spawn(const std::string& name, const std::vector<std::string>& argv) {
    const int n = starts[name]++;
    const std::string base = n == 0 ? name : name + "." + std::to_string(n);
    return Child(name, argv, path(base + ".out"), path(base + ".err"));
  }

  [[noreturn]] void fail(Child& c, const std::string& what) {
    throw LaunchError(c.name() + ": " + what + " (see " + c.err_path() + "): " + c.err_tail(600));
  }

  // Runs a tool to completion; its stdout lines.
  std::vector<std::string> tool(const std::string& name, const std::vector<std::string>& argv) {
    Child c = spawn(name, argv);
    const int st = c.wait(30s);
    if (st != 0) fail(c, "exited with " + std::to_string(st));
    return c.lines();
  }

  void start_server() {
    std::vector<std::string> a = {exe("icart-server"), "--garage", opt.garage_file, "--db", path("garage.db"),
                                  "--bind", "127.0.0.1", "--http", std::to_string(http), "--tcp", std::to_string(tcp),
                                  "--robots", std::to_string(robot_port), "--plan-clock", "robots",
                                  "--log-level", opt.server_log_level};
    a.insert(a.end(), opt.server_args.begin(), opt.server_args.end());
    server = spawn("server", a);
    std::string line;
    if (!server.wait_line([](const std::string& l) { return l.find("icart-server listening") != std::string::npos; },
                          opt.start_timeout, line))
      fail(server, "did not print its ports");
    http = port_after(line, "http=");
    tcp = port_after(line, "tcp=");
    robot_port = port_after(line, "robots=");
    if (http <= 0 || tcp <= 0 || robot_port <= 0) fail(server, "bad start line '" + line + "'");
  }

  void start_sim() {
    std::vector<std::string> a = {exe("icart-sim"), "--garage", opt.garage_file, "--clock",
                                  opt.lockstep ? "lockstep" : "realtime", "--listen", "127.0.0.1:0", "--control-port", "0"};
    const SimSensors& s = opt.sensors;
    a.insert(a.end(), {"--odometry-bias", std::to_string(s.odometry_bias), "--odometry-noise",
                       std::to_string(s.odometry_noise), "--pose-fix-rate", std::to_string(s.pose_fix_rate_hz),
                       "--pose-fix-noise", std::to_string(s.pose_fix_noise_m), "--pose-fix-noise-deg",
                       std::to_string(s.pose_fix_noise_deg), "--pose-fix-latency",
                       std::to_string(s.pose_fix_latency_s)});
    a.insert(a.end(), opt.sim_args.begin(), opt.sim_args.end());
    sim = spawn("sim", a);
    const auto ports = wait_sim_listening(sim, opt.start_timeout);
    if (!ports) fail(sim, "did not print its ports (a \"listening\" line with port and control_port)");
    sim_port = ports->port;
    control = ports->control_port;
  }

  void spawn_agent(const std::string& id, const std::vector<std::string>& extra) {
    std::vector<std::string> a = {exe("icart-agent"), "--id", id, "--hardware", "sim://127.0.0.1:" + std::to_string(sim_port),
                                  "--server", "127.0.0.1:" + std::to_string(robot_port), "--secret-file", path(id + ".secret")};
    a.insert(a.end(), opt.agent_args.begin(), opt.agent_args.end());
    if (auto it = opt.robot_args.find(id); it != opt.robot_args.end()) a.insert(a.end(), it->second.begin(), it->second.end());
    a.insert(a.end(), extra.begin(), extra.end());
    agents[id] = spawn("agent-" + id, a);
  }

  void await_configured(const std::string& id) {
    Child& c = agents.at(id);
    std::string line;
    if (!c.wait_line([](const std::string& l) { return l.find("\"configured\"") != std::string::npos; }, opt.start_timeout, line))
      fail(c, "did not print 'configured'");
  }

  void bring_up() {
    if (opt.garage_file.empty()) throw LaunchError("no garage file");
    opt.garage_file = fs::absolute(opt.garage_file).string();
    bin = !opt.bin_dir.empty() ? opt.bin_dir : (std::getenv("ICART_BIN_DIR") ? std::getenv("ICART_BIN_DIR") : self_dir());
    for (const char* n : {"icart-server", "icart-sim", "icart-agent"})
      if (::access(exe(n).c_str(), X_OK) != 0) throw LaunchError(exe(n) + " is not built");
    // Which robots: those of the chosen pairs (the server checks the file itself).
    std::ifstream gf(opt.garage_file);
    const json g = json::parse(gf, nullptr, false);
    if (!g.is_object() || !g.contains("pairs")) throw LaunchError(opt.garage_file + ": not a garage file");
    for (const auto& p : g["pairs"]) {
      const std::string id = p.value("id", "");
      if (!opt.pairs.empty() && std::find(opt.pairs.begin(), opt.pairs.end(), id) == opt.pairs.end()) continue;
      pairs.push_back(id);
      for (const auto& r : p["robots"]) robots.push_back(r.get<std::string>());
    }
    for (const auto& want : opt.pairs)
      if (std::find(pairs.begin(), pairs.end(), want) == pairs.end()) throw LaunchError("no pair '" + want + "' in " + opt.garage_file);
    if (robots.empty()) throw LaunchError("no robots to run");

    if (opt.run_dir.empty()) {
      // Under $TMPDIR (as std::filesystem::temp_directory_path), else /tmp.
      std::string tmpl = (fs::temp_directory_path() / "icart-garage-XXXXXX").string();
      if (!::mkdtemp(tmpl.data())) throw LaunchError("mkdtemp failed in " + fs::temp_directory_path().string());
      run_dir = tmpl;
    } else {
      run_dir = fs::absolute(opt.run_dir).string();
      fs::create_directories(run_dir);
    }
    const std::string db = path("garage.db");
    for (const auto& id : robots)
      tool("robot-add-" + id, {exe("icart-server"), "robot", "add", "--id", id, "--db", db, "--secret-file", path(id + ".secret")});
    auto token = [&](const std::string& role) {
      for (const auto& l : tool("token-" + role, {exe("icart-server"), "token", "create", "--role", role, "--db", db, "--label", "launcher"}))
        if (l.rfind("icart_", 0) == 0) return l;
      throw LaunchError("token create --role " + role + " printed no token");
    };
    op_token = token("operator");
    viewer_token = token("viewer");
    admin_token = token("admin");
    start_server();
    start_sim();
    for (const auto& id : robots) spawn_agent(id, {});
    for (const auto& id : robots) await_configured(id);
    if (!wait_idle(robots, opt.start_timeout)) throw LaunchError("robots did not all report idle within the start timeout");
  }

  bool wait_idle(const std::vector<std::string>& ids, std::chrono::milliseconds timeout) const {
    const RestClient c("127.0.0.1", http, viewer_token);
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      const HttpReply r = c.request("GET", "/api/v1/robots");
      if (r.status == 200) {
        const json j = json::parse(r.body, nullptr, false);
        if (j.is_object() && j.contains("robots")) {
          std::size_t idle = 0;
          for (const auto& x : j["robots"])
            if (std::find(ids.begin(), ids.end(), x.value("id", "")) != ids.end() && x.value("status", "") == "idle") ++idle;
          if (idle == ids.size()) return true;
        }
      }
      std::this_thread::sleep_for(50ms);
    }
    return false;
  }

  SimStatus stop_all() {
    if (stopped) return final_report.value_or(SimStatus{});
    stopped = true;
    // The server first: it keeps every acknowledged job as it stands; then
    // the simulator (its end report), then the agents (they see the end of
    // their hardware and exit by themselves).
    if (server.started()) server.stop(10s);
    if (sim.started()) {
      sim.stop(15s);
      for (auto it = sim.lines().rbegin(); it != sim.lines().rend(); ++it) {
        if (it->find("\"event\":\"end\"") != std::string::npos) {
          try {
            final_report = parse_sim_status(*it);
          } catch (const std::exception&) {
          }
          break;
        }
      }
    }
    for (auto& [id, a] : agents)
      if (a.started() && a.wait(3s) < 0) a.stop(3s);
    // Read every output file in full before the run dir may go (agent_lines() after stop()).
    server.poll();
    sim.poll();
    for (auto& [id, a] : agents) a.poll();
    if (opt.remove_run_dir && !run_dir.empty()) {
      std::error_code ec;
      fs::remove_all(run_dir, ec);
    }
    return final_report.value_or(SimStatus{});
  }

  Child& proc(Proc p) { return p == Proc::server ? server : sim; }
};

Garage::Garage(GarageOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->opt = std::move(options);
  try {
    impl_->bring_up();
  } catch (...) {
    impl_->stop_all();
    throw;
  }
}

Garage::~Garage() {
  try {
    impl_->stop_all();
  } catch (...) {
  }
}

const std::string& Garage::run_dir() const noexcept { return impl_->run_dir; }
std::string Garage::db_path() const { return impl_->path("garage.db"); }
const std::string& Garage::garage_file() const noexcept { return impl_->opt.garage_file; }
int Garage::http_port() const noexcept { return impl_->http; }
int Garage::tcp_port() const noexcept { return impl_->tcp; }
int Garage::robots_port() const noexcept { return impl_->robot_port; }
int Garage::sim_port() const noexcept { return impl_->sim_port; }
int Garage::control_port() const noexcept { return impl_->control; }
std::string Garage::dashboard_url() const { return "http://127.0.0.1:" + std::to_string(impl_->http) + "/"; }
const std::string& Garage::operator_token() const noexcept { return impl_->op_token; }
const std::string& Garage::viewer_token() const noexcept { return impl_->viewer_token; }
const std::string& Garage::admin_token() const noexcept { return impl_->admin_token; }
const std::vector<std::string>& Garage::robots() const noexcept { return impl_->robots; }
const std::vector<std::string>& Garage::pairs() const noexcept { return impl_->pairs; }
RestClient Garage::rest() const { return RestClient("127.0.0.1", impl_->http, impl_->op_token); }

std::string Garage::sim_command(const std::string& line) const {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) throw std::runtime_error("socket failed");
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(impl_->control));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  timeval tv{10, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    throw std::runtime_error("cannot reach the simulator's control channel");
  }
  const std::string out = line + "\n";
  std::size_t off = 0;
  while (off < out.size()) {
    const ssize_t n = ::send(fd, out.data() + off, out.size() - off, MSG_NOSIGNAL);
    if (n <= 0) {
      ::close(fd);
      throw std::runtime_error("control channel write failed");
    }
    off += static_cast<std::size_t>(n);
  }
  std::string in;
  char buf[16384];
  while (in.find('\n') == std::string::npos) {
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    in.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  if (in.find('\n') == std::string::npos) throw std::runtime_error("no answer on the simulator's control channel");
  return in.substr(0, in.find('\n'));
}

SimStatus Garage::sim_status() const { return parse_sim_status(sim_command(R"({"cmd":"status"})")); }

std::string Garage::place_car(const std::string& id, const std::string& at, double length_m, double width_m,
                              double mass_kg) const {
  json cmd{{"cmd", "place_car"}, {"id", id}, {"at", at}, {"length_m", length_m}, {"width_m", width_m}};
  if (mass_kg > 0) cmd["mass_kg"] = mass_kg;
  const json r = json::parse(sim_command(cmd.dump()), nullptr, false);
  if (r.is_object() && r.value("ok", false)) return "";
  return r.is_object() ? r.value("error", "refused") : "bad answer";
}

Submitted Garage::arrive_and_park(const std::string& plate, const std::string& bay, double length_m, double width_m,
                                  double mass_kg) const {
  const std::string err = place_car(plate, bay, length_m, width_m, mass_kg);
  if (!err.empty()) {
    Submitted s;
    s.error_code = "place_car";
    s.body = "place_car " + plate + "@" + bay + ": " + err;
    return s;
  }
  return rest().submit_park(plate, length_m, width_m, bay, "", mass_kg);
}

std::string Garage::remove_car(const std::string& id) const {
  const json r = json::parse(sim_command(json{{"cmd", "remove_car"}, {"id", id}}.dump()), nullptr, false);
  if (r.is_object() && r.value("ok", false)) return "";
  return r.is_object() ? r.value("error", "refused") : "bad answer";
}

bool Garage::wait_robots_idle(std::chrono::milliseconds timeout) const { return impl_->wait_idle(impl_->robots, timeout); }
bool Garage::wait_robots_idle(const std::vector<std::string>& ids, std::chrono::milliseconds timeout) const {
  return impl_->wait_idle(ids, timeout);
}

void Garage::signal(Proc p, int sig) { impl_->proc(p).signal(sig); }
void Garage::signal_agent(const std::string& robot, int sig) { impl_->agents.at(robot).signal(sig); }
bool Garage::alive(Proc p) { return impl_->proc(p).alive(); }
bool Garage::agent_alive(const std::string& robot) { return impl_->agents.at(robot).alive(); }
int Garage::wait_exit(Proc p, std::chrono::milliseconds timeout) { return impl_->proc(p).wait(timeout); }
int Garage::wait_agent_exit(const std::string& robot, std::chrono::milliseconds timeout) {
  return impl_->agents.at(robot).wait(timeout);
}

void Garage::restart_server() {
  if (impl_->server.alive()) throw std::logic_error("restart_server: the server is still running");
  (void)impl_->server.wait(5s);
  // The old listening sockets may linger a moment; retry the bind for a while.
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  for (;;) {
    try {
      impl_->start_server();
      return;
    } catch (const LaunchError&) {
      if (std::chrono::steady_clock::now() > deadline) throw;
      std::this_thread::sleep_for(200ms);
    }
  }
}

void Garage::restart_agent(const std::string& robot, const std::vector<std::string>& extra) {
  if (std::find(impl_->robots.begin(), impl_->robots.end(), robot) == impl_->robots.end())
    throw std::invalid_argument("no agent for robot " + robot);
  if (auto it = impl_->agents.find(robot); it != impl_->agents.end()) it->second.stop(3s);
  impl_->spawn_agent(robot, extra);
  impl_->await_configured(robot);
}

std::vector<std::string> Garage::agent_lines(const std::string& robot) const {
  return impl_->agents.at(robot).lines();
}

std::vector<std::string> Garage::lines(Proc p) const { return impl_->proc(p).lines(); }

SimStatus Garage::stop() { return impl_->stop_all(); }
const std::optional<SimStatus>& Garage::final_report() const noexcept { return impl_->final_report; }

}  // namespace icart::launch
