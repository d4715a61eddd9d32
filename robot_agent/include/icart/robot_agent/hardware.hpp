#pragma once
/// @file The robot's hardware as the agent sees it, with the lifecycle split
/// of ros2_control's hardware components: configure() may block and
/// allocate (connect, handshake, learn the robot's start pose); read() and
/// write() run in the 1 kHz loop and are real-time safe: no allocation, no
/// locks, no exceptions. The simulator is one implementation
/// (makeSimHardware); a driver for a real robot would be another, and the
/// agent would not change.
#include "icart/control/caster.hpp"
#include "icart/hw/protocol.hpp"
#include "icart/robot_agent/state.hpp"

#include <cstdint>
#include <memory>
#include <string>

namespace icart::robot_agent {

using control::Vec3;

/// Outcome of a hardware call.
enum class [[nodiscard]] HwStatus : std::uint8_t {
  kOk,      ///< a fresh sample (read) / the command was sent (write)
  kNoData,  ///< real time: no new sample since the last read (the last one is kept)
  kEnded,   ///< the hardware session ended normally (simulation over)
  kLost,    ///< the hardware stopped answering or the connection broke
  kError,   ///< misuse or malformed data
};

/// What configure() learns.
struct HardwareInfo {
  int robot = 0;              ///< index in the rig
  bool lockstep = true;       ///< the hardware is the clock (read() blocks until the next tick)
  double dt = 1e-3;           ///< control period [s]
  Vec3 base_pose = Vec3::Zero();  ///< initial pose (localisation at start)
  std::uint64_t ticks = 0;    ///< announced length of the session (0: open-ended)
  /// The force-sensing coupling's stiffness as the hardware is calibrated
  /// (zero: not reported; the agent keeps its configuration's).
  Vec3 coupling_stiffness = Vec3::Zero();
};

/// One period's readings.
struct SensorSample {
  std::uint64_t tick = 0;
  double t = 0.0;
  control::CasterState encoders;
  Vec3 wrench = Vec3::Zero();  ///< force sensor, base frame (fx, fy, mz)
  bool lifted = false;
  /// An absolute pose fix came with this sample (hw::kFlagPoseFix): the
  /// base pose, world frame, as measured at fix_t on this clock.
  bool pose_fix = false;
  Vec3 fix_pose = Vec3::Zero();
  double fix_t = 0.0;
};

/// One period's commands, with the status the agent reports alongside.
struct CommandSample {
  std::uint64_t tick = 0;
  control::CasterState casters;
  hw::Lift lift = hw::Lift::kKeep;
  AgentState state = AgentState::kIdle;
  StopCause cause = StopCause::kNone;
  Vec3 estimate = Vec3::Zero();  ///< diagnostics (see hw::Command)
  Vec3 aux = Vec3::Zero();
  Vec3 dx_fr = Vec3::Zero();
};

class HardwareInterface {
 public:
  virtual ~HardwareInterface() = default;
  /// Connects and learns the robot; may block and allocate. Not real-time.
  virtual HwStatus configure(HardwareInfo& info) = 0;
  /// Latest readings. Lockstep: blocks until the next tick arrives. Real-time safe.
  virtual HwStatus read(SensorSample& out) noexcept = 0;
  /// Sends the period's commands. Real-time safe.
  virtual HwStatus write(const CommandSample& cmd) noexcept = 0;
};

/// The simulator's hardware at host:port (icart-sim), as robot `want_robot`
/// (-1: any free). connect_timeout_ms bounds configure(); in lockstep read()
/// reports kLost after lost_timeout_ms without a frame, and polls (yielding
/// the CPU) for spin_us before it blocks on the socket.
std::unique_ptr<HardwareInterface> makeSimHardware(const std::string& host, int port, const std::string& robot_id,
                                                   int want_robot, int connect_timeout_ms = 10000,
                                                   int lost_timeout_ms = 5000, int spin_us = 0);

}  // namespace icart::robot_agent
