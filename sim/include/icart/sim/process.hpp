#pragma once
/// @file Child processes for launchers and tests: spawn with stdout on a
/// pipe (read line by line with a timeout), stderr to a file, and always
/// killed (SIGKILL) and reaped when the handle goes out of scope.
#include <string>
#include <vector>
#include <sys/types.h>

namespace icart::sim {

class ChildProcess {
 public:
  /// Starts argv[0] with the given arguments; stderr goes to stderr_path
  /// (empty: inherited). Throws std::runtime_error if it cannot start.
  ChildProcess(const std::vector<std::string>& argv, const std::string& stderr_path = "");
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  /// Next stdout line (without '\n'); false on EOF or timeout.
  bool readLine(std::string& line, int timeout_ms);
  /// Waits for exit; returns the exit status (128 + signal if killed), or -1 on timeout.
  int wait(int timeout_ms);
  void kill(int sig = 9) noexcept;
  pid_t pid() const noexcept { return pid_; }
  bool running() noexcept;
  /// Every stdout line read so far.
  const std::vector<std::string>& lines() const noexcept { return lines_; }
  /// Reads the rest of stdout until EOF (or timeout).
  void drain(int timeout_ms);

 private:
  pid_t pid_ = -1;
  int out_ = -1;
  int status_ = -1;
  bool reaped_ = false;
  std::string buf_;
  std::vector<std::string> lines_;
};

}  // namespace icart::sim
