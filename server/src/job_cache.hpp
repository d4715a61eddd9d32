#pragma once
// Read-through cache of GET /api/v1/jobs/{id} bodies. Every job write goes
// through this process (the engine), which invalidates the job's entry after
// its transaction commits; a body read from the DB is only cached if no
// invalidation at all happened while it was read, so a stale body can never
// be stored. Thread-safe.
#include <atomic>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>

namespace icart::server {

class JobCache {
 public:
  explicit JobCache(std::size_t max_entries = 200000) : max_(max_entries) {}

  std::optional<std::string> get(std::int64_t id) {
    std::lock_guard lk(mu_);
    auto it = map_.find(id);
    if (it == map_.end()) return std::nullopt;
    return it->second;
  }
  /// Read before loading from the DB; pass to put().
  std::uint64_t generation() const { return gen_.load(std::memory_order_acquire); }
  void put(std::int64_t id, std::string body, std::uint64_t gen_before_read) {
    std::lock_guard lk(mu_);
    if (gen_.load(std::memory_order_acquire) != gen_before_read) return;
    if (map_.size() >= max_) map_.clear();
    map_[id] = std::move(body);
  }
  void invalidate(std::int64_t id) {
    std::lock_guard lk(mu_);
    gen_.fetch_add(1, std::memory_order_acq_rel);
    map_.erase(id);
  }

 private:
  std::mutex mu_;
  std::unordered_map<std::int64_t, std::string> map_;
  std::atomic<std::uint64_t> gen_{0};
  std::size_t max_;
};

}  // namespace icart::server
