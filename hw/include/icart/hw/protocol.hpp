#pragma once
/// @file The hardware protocol between a robot's hardware (the simulator, or
/// a real robot's I/O board) and its agent: what the hardware sends every
/// control period (a sensor frame) and what the agent sends back (a command
/// frame), over one TCP connection per robot.
///
/// Frame = 12-byte header + payload, all fields little-endian:
///   bytes 0-3   magic "ICHW"
///   bytes 4-5   protocol version (kVersion)
///   bytes 6-7   message type (MsgType)
///   bytes 8-11  payload length (<= kMaxPayload; checked before buffering)
/// Every message has a fixed payload size; a frame whose length does not
/// match its type is rejected. Session:
///   agent -> Hello{robot_id, robot index wanted}
///   sim   -> Welcome{robot index, clock mode, dt, initial base pose, ticks,
///                  coupling stiffness}
///   sim   -> Sensor{tick k}   agent -> Command{tick k}   (every period)
///   sim   -> End{reason}
/// In lockstep mode the simulator advances tick k only after every connected
/// agent has sent Command{k}; in real-time mode it applies whatever command
/// arrived last. Encoding and decoding allocate nothing and never throw.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace icart::hw {

inline constexpr std::uint32_t kMagic = 0x57484349u;  // "ICHW" read little-endian
inline constexpr std::uint16_t kVersion = 3;
inline constexpr std::size_t kHeaderSize = 12;
inline constexpr std::size_t kMaxPayload = 256;
inline constexpr std::size_t kMaxFrame = kHeaderSize + kMaxPayload;
inline constexpr std::size_t kIdSize = 32;

enum class MsgType : std::uint16_t { kHello = 1, kWelcome = 2, kSensor = 3, kCommand = 4, kEnd = 5 };
enum class ClockMode : std::uint8_t { kLockstep = 0, kRealTime = 1 };

/// Lift actuator command.
enum class Lift : std::uint8_t { kKeep = 0, kUp = 1, kDown = 2 };

struct Hello {
  std::array<char, kIdSize> robot_id{};  ///< NUL-padded
  std::int32_t want_robot = -1;          ///< robot index asked for (-1: by id)
};
struct Welcome {
  std::uint32_t robot = 0;
  ClockMode mode = ClockMode::kLockstep;
  double dt = 1e-3;
  std::array<double, 3> base_pose{};  ///< initial pose of the base (localisation at start)
  std::uint64_t ticks = 0;            ///< ticks the run will last (0: open-ended)
  /// The calibration of the robot's force-sensing coupling: its stiffness
  /// (x, y [N/m], theta [N m/rad]), with which the agent turns a reading
  /// into the coupling's deflection.
  std::array<double, 3> coupling_stiffness{};
};
/// Sensor flags.
inline constexpr std::uint32_t kFlagLifted = 1u << 0;
/// This frame carries a new absolute pose fix (Sensor::fix_pose).
inline constexpr std::uint32_t kFlagPoseFix = 1u << 1;
struct Sensor {
  std::uint64_t tick = 0;
  double t = 0.0;
  std::array<double, 2> steer{};       ///< caster encoders [rad]
  std::array<double, 2> wheel_rate{};  ///< wheel encoders [rad/s]
  std::array<double, 3> wrench{};      ///< force sensor, base frame (fx, fy, mz)
  std::uint32_t flags = 0;
  /// With kFlagPoseFix: an absolute fix of the base pose (a lidar or
  /// floor-marker localiser; world frame, x, y [m], theta [rad]) and the
  /// instant it was measured (on this clock; earlier than t by the
  /// localiser's latency).
  std::array<double, 3> fix_pose{};
  double fix_t = 0.0;
};
struct Command {
  std::uint64_t tick = 0;
  std::array<double, 2> steer{};
  std::array<double, 2> wheel_rate{};
  Lift lift = Lift::kKeep;
  std::uint8_t state = 0;  ///< the agent's state, as its code (robot_agent::AgentState), for the record
  std::uint8_t cause = 0;  ///< its stop cause, as its code (robot_agent::StopCause), 0 if none
  /// Diagnostics recorded by the simulator, not used to simulate: the leader
  /// sends its reference r, its shift c and dx_fr; the follower its estimate
  /// x_ef, the dx_fr it holds, and zeros.
  std::array<double, 3> estimate{};
  std::array<double, 3> aux{};
  std::array<double, 3> dx_fr{};
};
/// The codes of Command::state and Command::cause. What they mean is the
/// agent's (robot_agent/state.hpp names its states and causes with these
/// values); the hardware only records them, and notes when a stopped agent
/// reports that it holds still.
inline constexpr std::uint8_t kStateHolding = 3;
inline constexpr std::uint8_t kLastCause = 7;
/// Names of the codes, for records ("?" for an unknown code).
std::string_view agent_state_name(std::uint8_t code) noexcept;
std::string_view stop_cause_name(std::uint8_t code) noexcept;

enum class EndReason : std::uint8_t { kFinished = 0, kShutdown = 1 };
struct End {
  std::uint64_t tick = 0;
  EndReason reason = EndReason::kFinished;
};

/// A decoded frame: `type` says which member is valid.
struct Frame {
  MsgType type = MsgType::kEnd;
  Hello hello;
  Welcome welcome;
  Sensor sensor;
  Command command;
  End end;
};

using Buffer = std::array<std::uint8_t, kMaxFrame>;

/// Encoders: write one whole frame into `out`, return its size.
std::size_t encode(const Hello& m, Buffer& out) noexcept;
std::size_t encode(const Welcome& m, Buffer& out) noexcept;
std::size_t encode(const Sensor& m, Buffer& out) noexcept;
std::size_t encode(const Command& m, Buffer& out) noexcept;
std::size_t encode(const End& m, Buffer& out) noexcept;

/// Incremental decoder with a fixed buffer: feed bytes, pull frames. Any
/// malformed header is a sticky error (the stream cannot be resynchronised:
/// close the connection).
class FrameReader {
 public:
  enum class Status : std::uint8_t { kFrame, kNeedMore, kBadMagic, kBadVersion, kBadType, kBadLength };

  /// Room for more bytes (write into space(), then commit(n)).
  std::uint8_t* space() noexcept { return buf_.data() + end_; }
  std::size_t space_size() const noexcept { return buf_.size() - end_; }
  void commit(std::size_t n) noexcept { end_ += n; }
  /// Copies bytes in (as many as fit; returns how many).
  std::size_t feed(const std::uint8_t* data, std::size_t n) noexcept;

  [[nodiscard]] Status next(Frame& out) noexcept;
  bool failed() const noexcept { return error_ != Status::kNeedMore; }

 private:
  std::array<std::uint8_t, 2 * kMaxFrame> buf_{};
  std::size_t begin_ = 0, end_ = 0;
  Status error_ = Status::kNeedMore;
};

std::string_view to_string(FrameReader::Status s) noexcept;

/// The fixed payload size of a message type (0 for an unknown type).
std::size_t payload_size(MsgType t) noexcept;

}  // namespace icart::hw
