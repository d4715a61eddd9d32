#pragma once
/// @file What Linux offers a 1 kHz loop: an absolute-deadline periodic clock
/// (clock_nanosleep TIMER_ABSTIME, so lateness does not accumulate), memory
/// locking, SCHED_FIFO where permitted, and a lock-free single-producer /
/// single-consumer queue for handing events from the loop to I/O threads.
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <string>
#include <time.h>

namespace icart::robot_agent {

/// What rtSetup() managed to do (each may be refused without privileges).
struct RtSetupResult {
  bool mlockall = false;
  bool sched_fifo = false;
  std::string detail;  ///< errno texts of what was refused
};
/// Locks memory (mlockall current+future) and/or asks SCHED_FIFO `priority`
/// for the calling thread. Call from the loop's thread before it starts.
RtSetupResult rtSetup(bool lock_memory, bool fifo, int priority = 80);

/// Absolute-deadline periodic wake-ups on CLOCK_MONOTONIC. wait() is real-time safe.
/// With spin_tail_us > 0 it sleeps until that long before each deadline and
/// polls the clock for the rest (hybrid wait: the kernel's wake-up latency
/// is hidden at the cost of that much CPU per period).
class PeriodicClock {
 public:
  explicit PeriodicClock(double period_s, int spin_tail_us = 0) noexcept;
  /// Sleeps until the next deadline; returns how late it woke [ns].
  std::int64_t wait() noexcept;
  /// Restarts the deadlines from now.
  void restart() noexcept;

 private:
  long period_ns_;
  long spin_ns_;
  timespec next_{};
};

/// Bounded lock-free SPSC queue of trivially copyable T (drops when full).
template <class T, std::size_t N>
class SpscQueue {
  static_assert((N & (N - 1)) == 0, "N must be a power of two");

 public:
  bool push(const T& v) noexcept {
    const std::size_t h = head_.load(std::memory_order_relaxed);
    if (h - tail_.load(std::memory_order_acquire) == N) return false;
    buf_[h & (N - 1)] = v;
    head_.store(h + 1, std::memory_order_release);
    return true;
  }
  bool pop(T& out) noexcept {
    const std::size_t t = tail_.load(std::memory_order_relaxed);
    if (t == head_.load(std::memory_order_acquire)) return false;
    out = buf_[t & (N - 1)];
    tail_.store(t + 1, std::memory_order_release);
    return true;
  }

 private:
  std::array<T, N> buf_{};
  alignas(64) std::atomic<std::size_t> head_{0};
  alignas(64) std::atomic<std::size_t> tail_{0};
};

}  // namespace icart::robot_agent
