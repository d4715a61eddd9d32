// icart-bench-api: starts its own icart-server on a temporary DB, drives it
// with icart-bench-api-load (a separate process, >= 100 connections), and
// prints one JSON object.
//
// Four phases, each --duration seconds, 128 keep-alive connections:
//  1. submissions as fast as possible (closed loop)  -> submit_per_s
//  2. reads of GET /jobs/{id} as fast as possible     -> read_per_s
//  3. submissions paced at --submit-rate (2000/s)     -> submit_p50/p99_ms
//  4. reads paced at --read-rate (10000/s)            -> read_p50/p99_ms
// p50_ms / p99_ms are the worse of phases 3 and 4: latency at the target
// load. (At saturation a closed loop's latency is connections/throughput by
// Little's law; those figures are reported too, as *_sat_*.)
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
fs::path self_dir() { return fs::read_symlink("/proc/self/exe").parent_path(); }

pid_t spawn(const std::vector<std::string>& args, int* out_fd, const std::string& err_path) {
  int fds[2];
  if (pipe(fds) != 0) throw std::runtime_error("pipe");
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(fds[1], 1);
    if (!err_path.empty()) {
      if (std::FILE* f = std::fopen(err_path.c_str(), "a")) dup2(fileno(f), 2);
    }
    close(fds[0]);
    close(fds[1]);
    std::vector<char*> argv;
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  close(fds[1]);
  *out_fd = fds[0];
  return pid;
}

std::string read_all(int fd) {
  std::string out;
  char buf[4096];
  ssize_t n;
  while ((n = read(fd, buf, sizeof buf)) > 0) out.append(buf, static_cast<std::size_t>(n));
  close(fd);
  return out;
}

/// CPU seconds (user + system) a process has used so far.
double cpu_seconds(pid_t pid) {
  std::FILE* f = std::fopen(("/proc/" + std::to_string(pid) + "/stat").c_str(), "r");
  if (!f) return 0;
  char buf[2048];
  const std::size_t n = std::fread(buf, 1, sizeof buf - 1, f);
  std::fclose(f);
  buf[n] = 0;
  // Fields after the parenthesised command name; utime and stime are 14 and 15.
  const char* p = std::strrchr(buf, ')');
  if (!p) return 0;
  unsigned long long utime = 0, stime = 0;
  int field = 2;
  for (const char* q = p + 1; *q && field < 15; ++q) {
    if (*q == ' ') {
      ++field;
      if (field == 14) utime = std::strtoull(q + 1, nullptr, 10);
      if (field == 15) stime = std::strtoull(q + 1, nullptr, 10);
    }
  }
  return static_cast<double>(utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

std::string run(const std::vector<std::string>& args, const std::string& err = "") {
  int fd = -1;
  const pid_t pid = spawn(args, &fd, err);
  std::string out = read_all(fd);
  int st = 0;
  waitpid(pid, &st, 0);
  if (!WIFEXITED(st) || WEXITSTATUS(st) != 0) throw std::runtime_error("failed: " + args[0]);
  return out;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"icart-bench-api: job API throughput and latency (durable SQLite)"};
  int connections = 128;
  double duration = 5.0;
  std::string garage = std::string(ICART_SOURCE_DIR) + "/garages/demo.json";
  std::string keep;
  double submit_rate = 2000, read_rate = 10000;
  app.add_option("--submit-rate", submit_rate, "paced submissions/s for the latency phase")->capture_default_str();
  app.add_option("--read-rate", read_rate, "paced reads/s for the latency phase")->capture_default_str();
  app.add_option("--connections", connections)->capture_default_str();
  app.add_option("--duration", duration, "seconds per phase")->capture_default_str();
  app.add_option("--garage", garage)->capture_default_str();
  app.add_option("--keep-dir", keep, "use this directory and keep it (DB, server log)");
  CLI11_PARSE(app, argc, argv);

  const fs::path bin = self_dir();
  fs::path dir;
  if (keep.empty()) {
    char tmpl[] = "/tmp/icart-bench-api-XXXXXX";
    dir = mkdtemp(tmpl);
  } else {
    dir = keep;
    fs::create_directories(dir);
  }
  const std::string db = (dir / "bench.db").string();
  const std::string server = (bin / "icart-server").string();
  const std::string load = (bin / "icart-bench-api-load").string();
  json result;
  pid_t srv = -1;
  try {
    std::string token = run({server, "token", "create", "--role", "operator", "--db", db});
    token.erase(token.find_last_not_of("\r\n") + 1);
    int out_fd = -1;
    srv = spawn({server, "--garage", garage, "--db", db, "--http", "0", "--tcp", "0", "--robots", "0",
                 "--log-level", "warn", "--max-connections", "4096",
                 "--max-connections-per-address", "4096"},
                &out_fd, (dir / "server.log").string());
    std::string line;
    while (line.find('\n') == std::string::npos) {
      pollfd p{out_fd, POLLIN, 0};
      if (poll(&p, 1, 30000) <= 0) throw std::runtime_error("server did not start");
      char buf[256];
      const ssize_t n = read(out_fd, buf, sizeof buf);
      if (n <= 0) throw std::runtime_error("server exited; see " + (dir / "server.log").string());
      line.append(buf, static_cast<std::size_t>(n));
    }
    const auto at = line.find("http=");
    if (at == std::string::npos) throw std::runtime_error("bad line " + line);
    const std::string port = std::to_string(std::stoi(line.substr(at + 5)));
    const std::string run_id = std::to_string(getpid());
    const std::string conns = std::to_string(connections), dur = std::to_string(duration);

    auto phase = [&](const std::string& mode, double rate, const std::string& tag, long long lo, long long hi) {
      std::vector<std::string> args = {load, "--port", port, "--token", token, "--mode", mode, "--connections",
                                       conns, "--duration", dur, "--run-id", run_id + tag, "--rate",
                                       std::to_string(rate)};
      if (mode == "read") {
        args.insert(args.end(), {"--id-min", std::to_string(lo), "--id-max", std::to_string(hi)});
      }
      const double cpu0 = cpu_seconds(srv);
      json r = json::parse(run(args));
      // Server CPU per answered request: a figure the other load on this
      // shared machine does not change much.
      const double ok = std::max(1.0, r["ok"].get<double>());
      r["server_cpu_us_per_request"] = (cpu_seconds(srv) - cpu0) * 1e6 / ok;
      return r;
    };
    json sub = phase("submit", 0, "S", 0, 0);
    const long long id_min = sub["id_min"], id_max = sub["id_max"];
    if (id_min < 1) throw std::runtime_error("no submission was acknowledged: " + sub.dump());
    json rd = phase("read", 0, "", id_min, id_max);
    json sub_paced = phase("submit", submit_rate, "P", 0, 0);
    json rd_paced = phase("read", read_rate, "", id_min, id_max);
    result = {{"submit_per_s", sub["per_s"]},
              {"read_per_s", rd["per_s"]},
              {"p50_ms", std::max(sub_paced["p50_ms"].get<double>(), rd_paced["p50_ms"].get<double>())},
              {"p99_ms", std::max(sub_paced["p99_ms"].get<double>(), rd_paced["p99_ms"].get<double>())},
              {"submit_p50_ms", sub_paced["p50_ms"]},
              {"submit_p99_ms", sub_paced["p99_ms"]},
              {"submit_paced_per_s", sub_paced["per_s"]},
              {"read_p50_ms", rd_paced["p50_ms"]},
              {"read_p99_ms", rd_paced["p99_ms"]},
              {"read_paced_per_s", rd_paced["per_s"]},
              {"submit_sat_p50_ms", sub["p50_ms"]},
              {"submit_sat_p99_ms", sub["p99_ms"]},
              {"read_sat_p50_ms", rd["p50_ms"]},
              {"read_sat_p99_ms", rd["p99_ms"]},
              {"server_cpu_us_per_submit", sub["server_cpu_us_per_request"]},
              {"server_cpu_us_per_read", rd["server_cpu_us_per_request"]},
              {"load_average_1m", [] {
                 double l = 0;
                 if (std::FILE* f = std::fopen("/proc/loadavg", "r")) {
                   if (std::fscanf(f, "%lf", &l) != 1) l = 0;
                   std::fclose(f);
                 }
                 return l;
               }()},
              {"errors", sub["errors"].get<long long>() + rd["errors"].get<long long>() +
                             sub_paced["errors"].get<long long>() + rd_paced["errors"].get<long long>()},
              {"jobs_acknowledged", sub["ok"].get<long long>() + sub_paced["ok"].get<long long>()},
              {"connections", connections},
              {"seconds_per_phase", duration},
              {"durability", "SQLite WAL, synchronous=FULL, group commit; 201 after COMMIT"}};
  } catch (const std::exception& e) {
    std::cerr << "icart-bench-api: " << e.what() << "\n";
    if (srv > 0) kill(srv, SIGKILL);
    return 1;
  }
  kill(srv, SIGTERM);
  int st = 0;
  waitpid(srv, &st, 0);
  if (keep.empty()) fs::remove_all(dir);
  std::cout << result.dump() << std::endl;
  return 0;
}
