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

PeriodicClock::PeriodicClock(double period_s) noexcept : period_ns_(std::lround(period_s * 1e9)) { restart(); }

void PeriodicClock::restart() noexcept { ::clock_gettime(CLOCK_MONOTONIC, &next_); }

std::int64_t PeriodicClock::wait() noexcept {
  next_.tv_nsec += period_ns_;
  while (next_.tv_nsec >= 1000000000L) {
    next_.tv_nsec -= 1000000000L;
    ++next_.tv_sec;
  }
  while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next_, nullptr) == EINTR) {
  }
  timespec now{};
  ::clock_gettime(CLOCK_MONOTONIC, &now);
  return static_cast<std::int64_t>(now.tv_sec - next_.tv_sec) * 1000000000LL + (now.tv_nsec - next_.tv_nsec);
}

}  // namespace icart::robot_agent
