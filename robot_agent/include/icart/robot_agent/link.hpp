#pragma once
/// @file The direct leader <-> follower link, over UDP on loopback.
///
/// The leader sends dx_fr (eq. 18) at the link rate (50 Hz by default); the
/// follower answers with a heartbeat at the same rate. Every datagram is one
/// fixed 56-byte LinkMessage: magic "ICLK", version, kind, a sequence number,
/// the sender's tick, dx_fr (zeros in a heartbeat) and the sender's stop
/// cause (non-zero once it has stopped). Nothing else crosses the link: the
/// follower never receives x_d. Receivers keep the newest sequence number and
/// drop older or malformed datagrams. send() and receive() never block,
/// allocate or throw.
#include "icart/control/types.hpp"
#include "icart/robot_agent/state.hpp"
#include "icart/hw/net.hpp"

#include <cstdint>
#include <random>
#include <string>

namespace icart::robot_agent {

enum class LinkKind : std::uint16_t { kDxFr = 1, kHeartbeat = 2 };

struct LinkMessage {
  LinkKind kind = LinkKind::kDxFr;
  std::uint32_t seq = 0;
  std::uint64_t tick = 0;
  control::Vec3 dx_fr = control::Vec3::Zero();
  StopCause cause = StopCause::kNone;
  std::uint8_t flags = 0;  ///< kLinkFlagDone: the leader finished the transport
};
inline constexpr std::uint8_t kLinkFlagDone = 1u << 0;
/// The leader's reference has been still for its settle time (the follower
/// then holds its estimate; see control::FollowerController::step). A bit,
/// not the reference: the follower still never receives x_d.
inline constexpr std::uint8_t kLinkFlagReferenceAtRest = 1u << 1;
/// The sender's paced stop is over: it holds (the leader's reference is
/// still and at rest). See AgentParams::stop_along_reference.
inline constexpr std::uint8_t kLinkFlagHolding = 1u << 2;

inline constexpr std::size_t kLinkDatagramSize = 56;
/// Wire form; false if the datagram is not a valid LinkMessage.
void encodeLink(const LinkMessage& m, std::uint8_t (&out)[kLinkDatagramSize]) noexcept;
bool decodeLink(const std::uint8_t* data, std::size_t n, LinkMessage& out) noexcept;

/// One end of the link.
class PartnerLink {
 public:
  /// Binds host:port (port 0: any; see port()). drop: probability of
  /// dropping each outgoing datagram (fault injection), drawn from a
  /// generator seeded with `seed` so that lockstep runs repeat exactly.
  PartnerLink(const std::string& host, int port, double drop = 0.0, std::uint64_t seed = 1);
  PartnerLink(PartnerLink&&) noexcept = default;

  /// Where to send. Without one, the link answers whoever wrote to it last.
  void setPeer(const std::string& host, int port);
  /// The same from an already resolved address (real-time safe).
  void setPeer(const hw::net::UdpPeer& peer) noexcept { peer_ = peer; }
  int port() const;

  /// Sends one message (or drops it, see drop). False if the socket refused it.
  bool send(const LinkMessage& m) noexcept;
  /// The next valid datagram, if any.
  bool receive(LinkMessage& out) noexcept;

  std::uint64_t sent() const noexcept { return sent_; }
  std::uint64_t dropped() const noexcept { return dropped_; }

 private:
  hw::net::Fd fd_;
  hw::net::UdpPeer peer_;
  double drop_;
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> uni_{0.0, 1.0};
  std::uint64_t sent_ = 0, dropped_ = 0;
};

}  // namespace icart::robot_agent
