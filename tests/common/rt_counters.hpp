#pragma once
// Counts heap allocations and mutex locks, for the real-time tests
// (tests/control/realtime_test.cpp, tests/robot_agent/realtime_test.cpp).
//
// This header DEFINES malloc, calloc, realloc and pthread_mutex_lock (Drake's
// limit_malloc idea): they replace the C library's for the whole binary,
// every library linked into it included, and count while armed. So:
// - include it in exactly one translation unit of a test binary, a binary of
//   its own (the replacements would reach every test linked with it);
// - link ${CMAKE_DL_LIBS} (dlsym finds the real pthread_mutex_lock);
// - build it only without sanitizers (ICART_SANITIZE off): they interpose
//   the same functions.
#include <dlfcn.h>
#include <pthread.h>

#include <atomic>
#include <cstddef>
#include <mutex>
#include <vector>

extern "C" void* __libc_malloc(std::size_t);
extern "C" void* __libc_calloc(std::size_t, std::size_t);
extern "C" void* __libc_realloc(void*, std::size_t);

namespace icart::test::rt {

inline std::atomic<bool> armed{false};
inline std::atomic<long> allocs{0};  ///< malloc/calloc/realloc calls while armed
inline std::atomic<long> locks{0};   ///< pthread_mutex_lock calls while armed

using LockFn = int (*)(pthread_mutex_t*);
inline LockFn real_lock = nullptr;

/// The C library's pthread_mutex_lock (looked up on first use); nullptr if
/// it cannot be found, which a test should assert against.
inline LockFn realLock() {
  if (!real_lock) real_lock = reinterpret_cast<LockFn>(dlsym(RTLD_NEXT, "pthread_mutex_lock"));
  return real_lock;
}

/// Zeroes the counters and arms them.
inline void arm() {
  allocs = 0;
  locks = 0;
  armed = true;
}
inline void disarm() { armed = false; }

/// Armed for its lifetime; the counters keep their values after it.
struct Guard {
  Guard() { arm(); }
  ~Guard() { disarm(); }
  Guard(const Guard&) = delete;
  Guard& operator=(const Guard&) = delete;
};

struct Counts {
  long allocs = 0, locks = 0;
};
/// The counts of a known allocation (a std::vector) and a known lock (a
/// std::mutex) made under a Guard: a test of the counters themselves
/// expects at least one of each.
inline Counts countAVectorAndAMutex() {
  std::mutex m;
  Counts c;
  {
    Guard g;
    std::vector<double> v(100);
    { std::lock_guard<std::mutex> l(m); }
    c.allocs = allocs;
    c.locks = locks;
    (void)v;
  }
  return c;
}

inline void count(std::atomic<long>& c) {
  if (armed.load(std::memory_order_relaxed)) c.fetch_add(1, std::memory_order_relaxed);
}

}  // namespace icart::test::rt

extern "C" void* malloc(std::size_t n) {
  icart::test::rt::count(icart::test::rt::allocs);
  return __libc_malloc(n);
}
extern "C" void* calloc(std::size_t a, std::size_t b) {
  icart::test::rt::count(icart::test::rt::allocs);
  return __libc_calloc(a, b);
}
extern "C" void* realloc(void* p, std::size_t n) {
  icart::test::rt::count(icart::test::rt::allocs);
  return __libc_realloc(p, n);
}
extern "C" int pthread_mutex_lock(pthread_mutex_t* m) {
  icart::test::rt::count(icart::test::rt::locks);
  return icart::test::rt::realLock()(m);
}
