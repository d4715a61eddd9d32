#include "icart/robot_agent/link.hpp"

#include <netinet/in.h>
#include <sys/socket.h>

#include <cstring>
#include <stdexcept>

namespace icart::robot_agent {

namespace {
constexpr std::uint32_t kLinkMagic = 0x4b4c4349u;  // "ICLK"
constexpr std::uint16_t kLinkVersion = 1;
}  // namespace

void encodeLink(const LinkMessage& m, std::uint8_t (&out)[kLinkDatagramSize]) noexcept {
  std::memset(out, 0, sizeof out);
  std::uint8_t* p = out;
  auto put = [&p](const auto& v) {
    std::memcpy(p, &v, sizeof v);
    p += sizeof v;
  };
  put(kLinkMagic);
  put(kLinkVersion);
  put(static_cast<std::uint16_t>(m.kind));
  put(m.seq);
  put(static_cast<std::uint32_t>(static_cast<std::uint32_t>(m.cause) | (static_cast<std::uint32_t>(m.flags) << 8)));
  put(m.tick);
  put(m.dx_fr.x());
  put(m.dx_fr.y());
  put(m.dx_fr.z());
}

bool decodeLink(const std::uint8_t* data, std::size_t n, LinkMessage& out) noexcept {
  if (n != kLinkDatagramSize) return false;
  const std::uint8_t* p = data;
  auto get = [&p](auto& v) {
    std::memcpy(&v, p, sizeof v);
    p += sizeof v;
  };
  std::uint32_t magic = 0, seq = 0, cause = 0;
  std::uint16_t version = 0, kind = 0;
  std::uint64_t tick = 0;
  double d[3];
  get(magic);
  get(version);
  get(kind);
  get(seq);
  get(cause);
  get(tick);
  get(d[0]);
  get(d[1]);
  get(d[2]);
  const std::uint32_t flags = cause >> 8;
  cause &= 0xffu;
  if (magic != kLinkMagic || version != kLinkVersion || (kind != 1 && kind != 2) || cause > 7 || flags > 0xffu) return false;
  out.flags = static_cast<std::uint8_t>(flags);
  out.kind = static_cast<LinkKind>(kind);
  out.seq = seq;
  out.cause = static_cast<StopCause>(cause);
  out.tick = tick;
  out.dx_fr = control::Vec3(d[0], d[1], d[2]);
  return out.dx_fr.allFinite();
}

PartnerLink::PartnerLink(const std::string& host, int port, double drop, std::uint64_t seed)
    : fd_(hw::net::bind_udp(host, port)), drop_(drop), rng_(seed) {
  if (!(drop >= 0.0 && drop <= 1.0)) throw std::invalid_argument("link drop probability must be in [0, 1]");
  hw::net::set_non_blocking(fd_.get(), true);
}

void PartnerLink::setPeer(const std::string& host, int port) { peer_ = hw::net::make_peer(host, port); }

int PartnerLink::port() const { return hw::net::local_port(fd_.get()); }

bool PartnerLink::send(const LinkMessage& m) noexcept {
  if (!peer_.valid) return false;
  ++sent_;
  if (drop_ > 0.0 && uni_(rng_) < drop_) {
    ++dropped_;
    return true;
  }
  std::uint8_t buf[kLinkDatagramSize];
  encodeLink(m, buf);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = peer_.addr;
  a.sin_port = peer_.port;
  return ::sendto(fd_.get(), buf, sizeof buf, MSG_DONTWAIT, reinterpret_cast<const sockaddr*>(&a), sizeof a) ==
         static_cast<ssize_t>(sizeof buf);
}

bool PartnerLink::receive(LinkMessage& out) noexcept {
  for (;;) {
    std::uint8_t buf[kLinkDatagramSize + 8];
    sockaddr_in from{};
    socklen_t len = sizeof from;
    const ssize_t n = ::recvfrom(fd_.get(), buf, sizeof buf, MSG_DONTWAIT, reinterpret_cast<sockaddr*>(&from), &len);
    if (n < 0) return false;
    if (!decodeLink(buf, static_cast<std::size_t>(n), out)) continue;  // not ours: ignore
    if (!peer_.valid) {
      peer_.addr = from.sin_addr.s_addr;
      peer_.port = from.sin_port;
      peer_.valid = true;
    }
    return true;
  }
}

}  // namespace icart::robot_agent
