#include "icart/robot_agent/rt.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <cerrno>
#include <cmath>
#include <cstring>

namespace icart::robot_agent {

RtSetupResult rtSetup(bool lock_memory, bool fifo, int priority) {
  RtSetupResult r;
  if (lock_memory) {
    r.mlockall = ::mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
    if (!r.mlockall) r.detail += std::string("mlockall: ") + std::strerror(errno) + "; ";
  }
  if (fifo) {
    sched_param sp{};
    sp.sched_priority = priority;
    const int e = ::pthread_setschedparam(::pthread_self(), SCHED_FIFO, &sp);
    r.sched_fifo = e == 0;
    if (!r.sched_fifo) r.detail += std::string("SCHED_FIFO: ") + std::strerror(e) + "; ";
  }
  return r;
}

PeriodicClock::PeriodicClock(double period_s, int spin_tail_us) noexcept
    : period_ns_(std::lround(period_s * 1e9)), spin_ns_(1000L * spin_tail_us) {
  restart();
}

namespace {
std::int64_t diffNs(const timespec& a, const timespec& b) noexcept {
  return static_cast<std::int64_t>(a.tv_sec - b.tv_sec) * 1000000000LL + (a.tv_nsec - b.tv_nsec);
}
}  // namespace

void PeriodicClock::restart() noexcept { ::clock_gettime(CLOCK_MONOTONIC, &next_); }

std::int64_t PeriodicClock::wait() noexcept {
  next_.tv_nsec += period_ns_;
  while (next_.tv_nsec >= 1000000000L) {
    next_.tv_nsec -= 1000000000L;
    ++next_.tv_sec;
  }
  timespec wake = next_;
  if (spin_ns_ > 0) {
    wake.tv_nsec -= spin_ns_;
    while (wake.tv_nsec < 0) {
      wake.tv_nsec += 1000000000L;
      --wake.tv_sec;
    }
  }
  while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &wake, nullptr) == EINTR) {
  }
  timespec now{};
  ::clock_gettime(CLOCK_MONOTONIC, &now);
  while (spin_ns_ > 0 && diffNs(now, next_) < 0) ::clock_gettime(CLOCK_MONOTONIC, &now);
  return diffNs(now, next_);
}

}  // namespace icart::robot_agent
