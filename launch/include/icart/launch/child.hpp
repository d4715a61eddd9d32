#pragma once
/// @file A child process of the launcher (and of tests that start one
/// program alone): stdout and stderr go to files (nothing to drain,
/// everything left for inspection), its own process group (a terminal's
/// Ctrl-C reaches the launcher alone, which then stops the children in
/// order), PR_SET_PDEATHSIG so it dies with the launcher. Lines of stdout are
/// read back from the file. Killed (SIGKILL) and reaped when the handle goes.
#include <sys/types.h>

#include <chrono>
#include <functional>
#include <string>
#include <vector>

namespace icart::launch {

class Child {
 public:
  Child() = default;
  /// Starts argv[0] (a path) with its arguments, stdout to out_path and
  /// stderr to err_path (both truncated). Throws std::runtime_error if it
  /// cannot start.
  Child(std::string name, const std::vector<std::string>& argv, const std::string& out_path, const std::string& err_path);
  ~Child();
  Child(Child&& o) noexcept;
  Child& operator=(Child&& o) noexcept;
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  bool started() const noexcept { return pid_ > 0; }
  pid_t pid() const noexcept { return pid_; }
  const std::string& name() const noexcept { return name_; }
  const std::string& out_path() const noexcept { return out_path_; }
  const std::string& err_path() const noexcept { return err_path_; }
  void signal(int sig) noexcept;
  bool alive();
  /// Exit status (128 + signal if killed), or -1 if still running after timeout.
  int wait(std::chrono::milliseconds timeout);
  /// SIGTERM, wait, then SIGKILL; returns the exit status.
  int stop(std::chrono::milliseconds grace);
  /// New complete stdout lines since the last call are appended to lines().
  void poll();
  const std::vector<std::string>& lines() { poll(); return lines_; }
  /// Waits for a stdout line for which pred is true; false on timeout or exit.
  bool wait_line(const std::function<bool(const std::string&)>& pred, std::chrono::milliseconds timeout, std::string& line);
  /// The tail of the stderr file (for error messages).
  std::string err_tail(std::size_t bytes = 2000) const;

 private:
  void reset() noexcept;
  std::string name_, out_path_, err_path_;
  pid_t pid_ = -1;
  bool reaped_ = false;
  int status_ = -1;
  long read_off_ = 0;
  std::string partial_;
  std::vector<std::string> lines_;
  std::size_t scanned_ = 0;
};

}  // namespace icart::launch
