#include "icart/sim/process.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <stdexcept>
#include <thread>

extern char** environ;

namespace icart::sim {

ChildProcess::ChildProcess(const std::vector<std::string>& argv, const std::string& stderr_path) {
  if (argv.empty()) throw std::invalid_argument("no program to start");
  int p[2];
  if (::pipe2(p, O_CLOEXEC) != 0) throw std::runtime_error("pipe failed");
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, p[1], 1);
  if (!stderr_path.empty()) posix_spawn_file_actions_addopen(&fa, 2, stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  const int e = ::posix_spawn(&pid_, args[0], &fa, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  ::close(p[1]);
  if (e != 0) {
    ::close(p[0]);
    throw std::runtime_error("cannot start " + argv[0] + ": " + std::strerror(e));
  }
  out_ = p[0];
}

ChildProcess::~ChildProcess() {
  kill(SIGKILL);
  (void)wait(5000);
  if (out_ >= 0) ::close(out_);
}

bool ChildProcess::readLine(std::string& line, int timeout_ms) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    if (const auto nl = buf_.find('\n'); nl != std::string::npos) {
      line = buf_.substr(0, nl);
      buf_.erase(0, nl + 1);
      lines_.push_back(line);
      return true;
    }
    if (out_ < 0) return false;
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) return false;
    pollfd pf{out_, POLLIN, 0};
    const int r = ::poll(&pf, 1, static_cast<int>(left));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    char tmp[4096];
    const ssize_t n = ::read(out_, tmp, sizeof tmp);
    if (n <= 0) {
      ::close(out_);
      out_ = -1;
      if (!buf_.empty()) {
        line = buf_;
        buf_.clear();
        lines_.push_back(line);
        return true;
      }
      return false;
    }
    buf_.append(tmp, static_cast<std::size_t>(n));
  }
}

void ChildProcess::drain(int timeout_ms) {
  std::string l;
  while (readLine(l, timeout_ms)) {
  }
}

int ChildProcess::wait(int timeout_ms) {
  if (reaped_) return status_;
  if (pid_ <= 0) return -1;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    int st = 0;
    const pid_t r = ::waitpid(pid_, &st, WNOHANG);
    if (r == pid_) {
      reaped_ = true;
      status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
      return status_;
    }
    if (r < 0) return -1;
    if (std::chrono::steady_clock::now() >= deadline) return -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

void ChildProcess::kill(int sig) noexcept {
  if (pid_ > 0 && !reaped_) ::kill(pid_, sig);
}

bool ChildProcess::running() noexcept { return wait(0) < 0 && !reaped_; }

}  // namespace icart::sim
