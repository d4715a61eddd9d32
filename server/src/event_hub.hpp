#pragma once
// Fan-out of change events to Server-Sent-Events subscribers.
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>

namespace icart::server {

class EventHub {
 public:
  using Sink = std::function<void(std::shared_ptr<const std::string>)>;

  /// The sink is called from the publishing thread; it must not block.
  std::uint64_t subscribe(Sink s) {
    std::lock_guard lk(mu_);
    sinks_.emplace(++next_, std::move(s));
    return next_;
  }
  void unsubscribe(std::uint64_t id) {
    std::lock_guard lk(mu_);
    sinks_.erase(id);
  }
  /// `data` is one JSON object (no newlines); sent as "event: type".
  void publish(const std::string& type, const std::string& data) {
    auto msg = std::make_shared<const std::string>("event: " + type + "\ndata: " + data + "\n\n");
    std::lock_guard lk(mu_);
    for (auto& [id, s] : sinks_) s(msg);
  }
  std::size_t subscribers() const {
    std::lock_guard lk(mu_);
    return sinks_.size();
  }

 private:
  mutable std::mutex mu_;
  std::map<std::uint64_t, Sink> sinks_;
  std::uint64_t next_ = 0;
};

}  // namespace icart::server
