#pragma once
// A robot-protocol client for tests: speaks the real framing and messages.
#include <optional>
#include <string>

#include "harness.hpp"
#include "icart/api/framing.hpp"
#include "icart/api/robot_protocol.hpp"

namespace icart::test {
namespace rp = api::robot;

class RobotClient {
 public:
  explicit RobotClient(unsigned short port) : conn_(port) {}

  void send(const rp::Message& m) { conn_.send_all(api::encode_frame(rp::encode(m))); }
  void send_raw(const std::string& bytes) { conn_.send_all(bytes); }

  /// Next message within the timeout, or nothing (timeout or closed).
  std::optional<rp::Message> recv(std::chrono::milliseconds timeout = 5s) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    std::string payload;
    for (;;) {
      if (dec_.next(payload) == api::FrameDecoder::Status::frame) {
        auto m = rp::decode(payload);
        if (!m.ok()) return std::nullopt;
        return *m.value;
      }
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0 || conn_.closed()) return std::nullopt;
      const std::string got = conn_.read_some(left);
      dec_.feed(got);
    }
  }
  /// Skips heartbeat acks; returns the next message of type T.
  template <class T>
  std::optional<T> expect(std::chrono::milliseconds timeout = 5s) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      auto m = recv(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()));
      if (!m) return std::nullopt;
      if (auto* t = std::get_if<T>(&*m)) return *t;
    }
    return std::nullopt;
  }

  /// Hello, challenge, response; returns the AuthResult.
  std::optional<rp::AuthResult> authenticate(const std::string& id, const std::string& secret,
                                             const std::string& link = "127.0.0.1:0") {
    send(rp::Hello{id, rp::kProtocolVersion, link});
    auto ch = expect<rp::Challenge>();
    if (!ch) return std::nullopt;
    send(rp::AuthResponse{rp::challenge_mac(secret, id, ch->nonce)});
    return expect<rp::AuthResult>();
  }
  /// Waits for the connection to close.
  bool wait_closed(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (!conn_.closed() && std::chrono::steady_clock::now() < deadline) {
      dec_.feed(conn_.read_some(50ms));
    }
    return conn_.closed();
  }

 private:
  Conn conn_;
  api::FrameDecoder dec_;
};

inline void add_robot(const fs::path& db, const std::string& id, const std::string& secret, const fs::path& dir) {
  const fs::path f = dir / (id + ".secret");
  {
    std::FILE* out = std::fopen(f.c_str(), "w");
    std::fputs((secret + "\n").c_str(), out);
    std::fclose(out);
  }
  auto [rc, text] = run({server_bin(), "robot", "add", "--id", id, "--db", db.string(), "--secret-file", f.string()});
  if (rc != 0) throw std::runtime_error("robot add failed: " + text);
}

}  // namespace icart::test
