#include "icart/hw/protocol.hpp"

#include <bit>
#include <cstring>

namespace icart::hw {

static_assert(std::endian::native == std::endian::little, "the hardware protocol is little-endian; add byte swaps");

namespace {

struct Writer {
  std::uint8_t* p;
  template <class T>
  void put(const T& v) noexcept {
    std::memcpy(p, &v, sizeof(T));
    p += sizeof(T);
  }
  template <class T, std::size_t N>
  void put(const std::array<T, N>& a) noexcept {
    for (const T& v : a) put(v);
  }
};

struct Reader {
  const std::uint8_t* p;
  template <class T>
  void get(T& v) noexcept {
    std::memcpy(&v, p, sizeof(T));
    p += sizeof(T);
  }
  template <class T, std::size_t N>
  void get(std::array<T, N>& a) noexcept {
    for (T& v : a) get(v);
  }
};

constexpr std::size_t kHelloSize = kIdSize + 4;
constexpr std::size_t kWelcomeSize = 4 + 1 + 8 + 24 + 8 + 24;
constexpr std::size_t kSensorSize = 8 + 8 + 16 + 16 + 24 + 4 + 24 + 8;
constexpr std::size_t kCommandSize = 8 + 16 + 16 + 3 + 72;
constexpr std::size_t kEndSize = 8 + 1;
static_assert(kCommandSize <= kMaxPayload && kSensorSize <= kMaxPayload);

Writer header(MsgType t, Buffer& out) noexcept {
  Writer w{out.data()};
  w.put(kMagic);
  w.put(kVersion);
  w.put(static_cast<std::uint16_t>(t));
  w.put(static_cast<std::uint32_t>(payload_size(t)));
  return w;
}

std::size_t done(const Writer& w, const Buffer& out) noexcept { return static_cast<std::size_t>(w.p - out.data()); }

}  // namespace

std::size_t payload_size(MsgType t) noexcept {
  switch (t) {
    case MsgType::kHello: return kHelloSize;
    case MsgType::kWelcome: return kWelcomeSize;
    case MsgType::kSensor: return kSensorSize;
    case MsgType::kCommand: return kCommandSize;
    case MsgType::kEnd: return kEndSize;
  }
  return 0;
}

std::size_t encode(const Hello& m, Buffer& out) noexcept {
  Writer w = header(MsgType::kHello, out);
  w.put(m.robot_id);
  w.put(m.want_robot);
  return done(w, out);
}
std::size_t encode(const Welcome& m, Buffer& out) noexcept {
  Writer w = header(MsgType::kWelcome, out);
  w.put(m.robot);
  w.put(static_cast<std::uint8_t>(m.mode));
  w.put(m.dt);
  w.put(m.base_pose);
  w.put(m.ticks);
  w.put(m.coupling_stiffness);
  return done(w, out);
}
std::size_t encode(const Sensor& m, Buffer& out) noexcept {
  Writer w = header(MsgType::kSensor, out);
  w.put(m.tick);
  w.put(m.t);
  w.put(m.steer);
  w.put(m.wheel_rate);
  w.put(m.wrench);
  w.put(m.flags);
  w.put(m.fix_pose);
  w.put(m.fix_t);
  return done(w, out);
}
std::size_t encode(const Command& m, Buffer& out) noexcept {
  Writer w = header(MsgType::kCommand, out);
  w.put(m.tick);
  w.put(m.steer);
  w.put(m.wheel_rate);
  w.put(static_cast<std::uint8_t>(m.lift));
  w.put(m.state);
  w.put(m.cause);
  w.put(m.estimate);
  w.put(m.aux);
  w.put(m.dx_fr);
  return done(w, out);
}
std::size_t encode(const End& m, Buffer& out) noexcept {
  Writer w = header(MsgType::kEnd, out);
  w.put(m.tick);
  w.put(static_cast<std::uint8_t>(m.reason));
  return done(w, out);
}

std::size_t FrameReader::feed(const std::uint8_t* data, std::size_t n) noexcept {
  if (begin_ > 0 && space_size() < n) {  // compact
    std::memmove(buf_.data(), buf_.data() + begin_, end_ - begin_);
    end_ -= begin_;
    begin_ = 0;
  }
  const std::size_t k = n < space_size() ? n : space_size();
  std::memcpy(space(), data, k);
  end_ += k;
  return k;
}

FrameReader::Status FrameReader::next(Frame& out) noexcept {
  if (failed()) return error_;
  if (end_ - begin_ < kHeaderSize) {
    if (begin_ == end_) begin_ = end_ = 0;
    else if (begin_ > 0 && space_size() < kMaxFrame) {
      std::memmove(buf_.data(), buf_.data() + begin_, end_ - begin_);
      end_ -= begin_;
      begin_ = 0;
    }
    return Status::kNeedMore;
  }
  Reader r{buf_.data() + begin_};
  std::uint32_t magic = 0, len = 0;
  std::uint16_t version = 0, type = 0;
  r.get(magic);
  r.get(version);
  r.get(type);
  r.get(len);
  if (magic != kMagic) return error_ = Status::kBadMagic;
  if (version != kVersion) return error_ = Status::kBadVersion;
  const auto t = static_cast<MsgType>(type);
  const std::size_t want = payload_size(t);
  if (want == 0) return error_ = Status::kBadType;
  if (len != want) return error_ = Status::kBadLength;
  if (end_ - begin_ < kHeaderSize + len) {
    if (begin_ > 0 && space_size() < kMaxFrame) {
      std::memmove(buf_.data(), buf_.data() + begin_, end_ - begin_);
      end_ -= begin_;
      begin_ = 0;
    }
    return Status::kNeedMore;
  }
  out.type = t;
  switch (t) {
    case MsgType::kHello:
      r.get(out.hello.robot_id);
      out.hello.robot_id.back() = '\0';
      r.get(out.hello.want_robot);
      break;
    case MsgType::kWelcome: {
      std::uint8_t mode = 0;
      r.get(out.welcome.robot);
      r.get(mode);
      out.welcome.mode = mode == 1 ? ClockMode::kRealTime : ClockMode::kLockstep;
      r.get(out.welcome.dt);
      r.get(out.welcome.base_pose);
      r.get(out.welcome.ticks);
      r.get(out.welcome.coupling_stiffness);
      break;
    }
    case MsgType::kSensor:
      r.get(out.sensor.tick);
      r.get(out.sensor.t);
      r.get(out.sensor.steer);
      r.get(out.sensor.wheel_rate);
      r.get(out.sensor.wrench);
      r.get(out.sensor.flags);
      r.get(out.sensor.fix_pose);
      r.get(out.sensor.fix_t);
      break;
    case MsgType::kCommand: {
      std::uint8_t lift = 0;
      r.get(out.command.tick);
      r.get(out.command.steer);
      r.get(out.command.wheel_rate);
      r.get(lift);
      out.command.lift = lift <= 2 ? static_cast<Lift>(lift) : Lift::kKeep;
      r.get(out.command.state);
      r.get(out.command.cause);
      r.get(out.command.estimate);
      r.get(out.command.aux);
      r.get(out.command.dx_fr);
      break;
    }
    case MsgType::kEnd: {
      std::uint8_t reason = 0;
      r.get(out.end.tick);
      r.get(reason);
      out.end.reason = reason == 1 ? EndReason::kShutdown : EndReason::kFinished;
      break;
    }
  }
  begin_ += kHeaderSize + len;
  if (begin_ == end_) begin_ = end_ = 0;
  return Status::kFrame;
}

std::string_view to_string(FrameReader::Status s) noexcept {
  switch (s) {
    case FrameReader::Status::kFrame: return "frame";
    case FrameReader::Status::kNeedMore: return "need more";
    case FrameReader::Status::kBadMagic: return "bad magic";
    case FrameReader::Status::kBadVersion: return "unsupported protocol version";
    case FrameReader::Status::kBadType: return "unknown message type";
    case FrameReader::Status::kBadLength: return "payload length does not match its type";
  }
  return "?";
}

std::string_view agent_state_name(std::uint8_t code) noexcept {
  constexpr std::array<std::string_view, 5> kNames{"idle", "running", "stopping", "holding", "done"};
  return code < kNames.size() ? kNames[code] : "?";
}

std::string_view stop_cause_name(std::uint8_t code) noexcept {
  constexpr std::array<std::string_view, kLastCause + 1> kNames{
      "none", "internal force limit", "tracking error limit", "link lost", "partner stopped",
      "server lost", "cancel", "hardware lost"};
  return code < kNames.size() ? kNames[code] : "?";
}

}  // namespace icart::hw
