#pragma once
/// @file Small POSIX socket helpers for loopback links (TCP and UDP). Setup
/// functions throw std::runtime_error with the errno text; the per-period
/// send/receive helpers never throw or allocate.
#include <cstddef>
#include <cstdint>
#include <string>

namespace icart::hw::net {

/// Owns a file descriptor.
class Fd {
 public:
  Fd() = default;
  explicit Fd(int fd) noexcept : fd_(fd) {}
  Fd(Fd&& o) noexcept : fd_(o.release()) {}
  Fd& operator=(Fd&& o) noexcept;
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd();
  int get() const noexcept { return fd_; }
  int release() noexcept {
    const int f = fd_;
    fd_ = -1;
    return f;
  }
  void reset() noexcept;
  explicit operator bool() const noexcept { return fd_ >= 0; }

 private:
  int fd_ = -1;
};

/// "host:port" (optionally prefixed "scheme://"); throws std::invalid_argument.
struct Endpoint {
  std::string host;
  int port = 0;
};
Endpoint parse_endpoint(const std::string& text);

/// A listening TCP socket; port 0 picks a free one (see local_port()).
Fd listen_tcp(const std::string& host, int port);
/// Connects (blocking, with TCP_NODELAY); retries for up to timeout_ms.
Fd connect_tcp(const std::string& host, int port, int timeout_ms);
/// A UDP socket bound to host:port (port 0: any free port).
Fd bind_udp(const std::string& host, int port);
/// The port a socket is bound to.
int local_port(int fd);
/// TCP_NODELAY on an accepted socket.
void set_no_delay(int fd);
/// Accepts one pending connection (close-on-exec, TCP_NODELAY); an invalid
/// Fd if there was none or accept failed.
Fd accept_tcp(int listen_fd);
/// SO_RCVTIMEO (0: none).
void set_recv_timeout(int fd, int timeout_ms);
void set_non_blocking(int fd, bool on);

/// Writes all bytes (blocking; MSG_NOSIGNAL). False on error.
bool send_all(int fd, const void* data, std::size_t n) noexcept;

/// Resolves an IPv4 dotted address and port into an opaque sockaddr blob.
struct UdpPeer {
  std::uint32_t addr = 0;  ///< network order
  std::uint16_t port = 0;  ///< network order
  bool valid = false;
};
UdpPeer make_peer(const std::string& host, int port);

}  // namespace icart::hw::net
