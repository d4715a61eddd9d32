#pragma once
/// @file The agent's state and the causes of its stops. The agent reports
/// both to its hardware every period (hw::Command::state and ::cause, as
/// these values) and sends its stop cause to its partner.
#include "icart/hw/protocol.hpp"

#include <cstdint>
#include <string_view>

namespace icart::robot_agent {

enum class AgentState : std::uint8_t { kIdle = 0, kRunning = 1, kStopping = 2, kHolding = 3, kDone = 4 };

/// Why an agent stopped.
enum class StopCause : std::uint8_t {
  kNone = 0,
  kForceLimit = 1,     ///< its coupling force passed the internal-force limit
  kTrackingLimit = 2,  ///< its tracking error passed the limit
  kLinkLost = 3,       ///< the partner link was silent longer than the timeout
  kPeerStopped = 4,    ///< the partner reported a stop
  kServerLost = 5,     ///< the server's heartbeats stopped
  kCancel = 6,         ///< cancelled (server Stop, or a signal)
  kHardwareLost = 7,   ///< the hardware stopped answering
};

static_assert(static_cast<std::uint8_t>(AgentState::kHolding) == hw::kStateHolding);
static_assert(static_cast<std::uint8_t>(StopCause::kHardwareLost) == hw::kLastCause);

constexpr std::uint8_t code(AgentState s) noexcept { return static_cast<std::uint8_t>(s); }
constexpr std::uint8_t code(StopCause c) noexcept { return static_cast<std::uint8_t>(c); }
inline std::string_view to_string(AgentState s) noexcept { return hw::agent_state_name(code(s)); }
inline std::string_view to_string(StopCause c) noexcept { return hw::stop_cause_name(code(c)); }

}  // namespace icart::robot_agent
