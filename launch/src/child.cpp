#include "icart/launch/child.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <thread>

namespace icart::launch {

Child::Child(std::string name, const std::vector<std::string>& argv, const std::string& out_path,
             const std::string& err_path)
    : name_(std::move(name)), out_path_(out_path), err_path_(err_path) {
  if (argv.empty()) throw std::invalid_argument("no program to start");
  if (::access(argv[0].c_str(), X_OK) != 0) throw std::runtime_error("cannot run " + argv[0] + ": " + std::strerror(errno));
  // Everything the child needs is prepared before fork (only async-signal-safe calls after it).
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  const int out = ::open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  const int err = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (out < 0 || err < 0) {
    if (out >= 0) ::close(out);
    if (err >= 0) ::close(err);
    throw std::runtime_error("cannot create " + out_path + " / " + err_path);
  }
  const pid_t parent = ::getpid();
  sigset_t none;
  sigemptyset(&none);
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(out);
    ::close(err);
    throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
  }
  if (pid == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(126);
    ::setpgid(0, 0);
    ::sigprocmask(SIG_SETMASK, &none, nullptr);
    ::signal(SIGINT, SIG_DFL);
    ::signal(SIGTERM, SIG_DFL);
    ::signal(SIGPIPE, SIG_DFL);
    ::dup2(out, 1);
    ::dup2(err, 2);
    ::execv(args[0], args.data());
    ::_exit(127);
  }
  ::close(out);
  ::close(err);
  pid_ = pid;
}

Child::~Child() {
  if (pid_ > 0 && !reaped_) {
    signal(SIGKILL);
    (void)wait(std::chrono::milliseconds(5000));
  }
}

Child::Child(Child&& o) noexcept { *this = std::move(o); }

Child& Child::operator=(Child&& o) noexcept {
  if (this != &o) {
    if (pid_ > 0 && !reaped_) {
      signal(SIGKILL);
      (void)wait(std::chrono::milliseconds(5000));
    }
    name_ = std::move(o.name_);
    out_path_ = std::move(o.out_path_);
    err_path_ = std::move(o.err_path_);
    pid_ = o.pid_;
    reaped_ = o.reaped_;
    status_ = o.status_;
    read_off_ = o.read_off_;
    partial_ = std::move(o.partial_);
    lines_ = std::move(o.lines_);
    scanned_ = o.scanned_;
    o.reset();
  }
  return *this;
}

void Child::reset() noexcept {
  pid_ = -1;
  reaped_ = false;
  status_ = -1;
  read_off_ = 0;
  scanned_ = 0;
}

void Child::signal(int sig) noexcept {
  if (pid_ > 0 && !reaped_) ::kill(pid_, sig);
}

int Child::wait(std::chrono::milliseconds timeout) {
  if (reaped_) return status_;
  if (pid_ <= 0) return -1;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    int st = 0;
    const pid_t r = ::waitpid(pid_, &st, WNOHANG);
    if (r == pid_) {
      reaped_ = true;
      status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
      return status_;
    }
    if (r < 0 && errno != EINTR) return -1;
    if (std::chrono::steady_clock::now() >= deadline) return -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

bool Child::alive() { return pid_ > 0 && !reaped_ && wait(std::chrono::milliseconds(0)) < 0 && !reaped_; }

int Child::stop(std::chrono::milliseconds grace) {
  if (pid_ <= 0) return -1;
  if (reaped_) return status_;
  signal(SIGTERM);
  int st = wait(grace);
  if (st < 0) {
    signal(SIGKILL);
    st = wait(std::chrono::milliseconds(5000));
  }
  return st;
}

void Child::poll() {
  if (out_path_.empty()) return;
  std::FILE* f = std::fopen(out_path_.c_str(), "rb");
  if (!f) return;
  if (std::fseek(f, read_off_, SEEK_SET) == 0) {
    char buf[65536];
    std::size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) {
      partial_.append(buf, n);
      read_off_ += static_cast<long>(n);
    }
  }
  std::fclose(f);
  std::size_t nl;
  while ((nl = partial_.find('\n')) != std::string::npos) {
    lines_.push_back(partial_.substr(0, nl));
    partial_.erase(0, nl + 1);
  }
}

bool Child::wait_line(const std::function<bool(const std::string&)>& pred, std::chrono::milliseconds timeout,
                      std::string& line) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    poll();
    for (; scanned_ < lines_.size(); ++scanned_) {
      if (pred(lines_[scanned_])) {
        line = lines_[scanned_++];
        return true;
      }
    }
    if (!alive()) {
      poll();
      for (; scanned_ < lines_.size(); ++scanned_)
        if (pred(lines_[scanned_])) {
          line = lines_[scanned_++];
          return true;
        }
      return false;
    }
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

std::string Child::err_tail(std::size_t bytes) const {
  std::string s;
  if (std::FILE* f = std::fopen(err_path_.c_str(), "rb")) {
    char buf[8192];
    std::size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) s.append(buf, n);
    std::fclose(f);
  }
  return s.size() > bytes ? s.substr(s.size() - bytes) : s;
}

}  // namespace icart::launch
