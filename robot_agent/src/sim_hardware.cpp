#include "icart/robot_agent/hardware.hpp"
#include "icart/hw/net.hpp"

#include <sched.h>
#include <sys/socket.h>
#include <time.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace icart::robot_agent {


namespace {

/// The simulator over TCP. In lockstep the control thread itself waits on
/// the socket (the simulator is the clock, so there is no deadline to miss);
/// in real time read() drains the socket without blocking and keeps the
/// newest frame. Either way read()/write() are bounded system calls into
/// a fixed buffer: no allocation, no locks.
class SimHardware final : public HardwareInterface {
 public:
  SimHardware(std::string host, int port, std::string id, int want, int connect_ms, int lost_ms, int spin_us)
      : host_(std::move(host)),
        port_(port),
        id_(std::move(id)),
        want_(want),
        connect_ms_(connect_ms),
        lost_ms_(lost_ms),
        spin_us_(spin_us) {}

  HwStatus configure(HardwareInfo& info) override {
    fd_ = hw::net::connect_tcp(host_, port_, connect_ms_);
    hw::Hello h;
    std::strncpy(h.robot_id.data(), id_.c_str(), h.robot_id.size() - 1);
    h.want_robot = want_;
    hw::Buffer b;
    if (!hw::net::send_all(fd_.get(), b.data(), hw::encode(h, b))) return HwStatus::kLost;
    hw::net::set_recv_timeout(fd_.get(), connect_ms_);
    hw::Frame f;
    for (;;) {
      const auto st = pull(f, true);
      if (st != HwStatus::kOk) return st;
      if (f.type == hw::MsgType::kWelcome) break;
      if (f.type == hw::MsgType::kEnd) return HwStatus::kEnded;
    }
    info.robot = static_cast<int>(f.welcome.robot);
    info.lockstep = f.welcome.mode == hw::ClockMode::kLockstep;
    info.dt = f.welcome.dt;
    info.base_pose = Vec3(f.welcome.base_pose[0], f.welcome.base_pose[1], f.welcome.base_pose[2]);
    info.ticks = f.welcome.ticks;
    info.coupling_stiffness = Vec3(f.welcome.coupling_stiffness[0], f.welcome.coupling_stiffness[1],
                                   f.welcome.coupling_stiffness[2]);
    lockstep_ = info.lockstep;
    if (lockstep_) hw::net::set_recv_timeout(fd_.get(), lost_ms_);
    else hw::net::set_non_blocking(fd_.get(), true);
    return HwStatus::kOk;
  }

  HwStatus read(SensorSample& out) noexcept override {
    if (!fd_) return HwStatus::kError;
    hw::Frame f;
    bool fresh = false;
    for (;;) {
      const HwStatus st = pull(f, lockstep_ && !fresh);
      if (st == HwStatus::kNoData) break;
      if (st != HwStatus::kOk) return st;
      if (f.type == hw::MsgType::kEnd) return HwStatus::kEnded;
      if (f.type != hw::MsgType::kSensor) continue;
      const hw::Sensor& s = f.sensor;
      out.tick = s.tick;
      out.t = s.t;
      out.encoders.steer = s.steer;
      out.encoders.wheel_rate = s.wheel_rate;
      out.wrench = Vec3(s.wrench[0], s.wrench[1], s.wrench[2]);
      out.lifted = (s.flags & hw::kFlagLifted) != 0;
      out.pose_fix = (s.flags & hw::kFlagPoseFix) != 0;
      out.fix_pose = Vec3(s.fix_pose[0], s.fix_pose[1], s.fix_pose[2]);
      out.fix_t = s.fix_t;
      fresh = true;
      if (lockstep_) break;  // one tick at a time
    }
    return fresh ? HwStatus::kOk : HwStatus::kNoData;
  }

  HwStatus write(const CommandSample& c) noexcept override {
    if (!fd_) return HwStatus::kError;
    hw::Command m;
    m.tick = c.tick;
    m.steer = c.casters.steer;
    m.wheel_rate = c.casters.wheel_rate;
    m.lift = c.lift;
    m.state = static_cast<std::uint8_t>(c.state);
    m.cause = static_cast<std::uint8_t>(c.cause);
    m.estimate = {c.estimate.x(), c.estimate.y(), c.estimate.z()};
    m.aux = {c.aux.x(), c.aux.y(), c.aux.z()};
    m.dx_fr = {c.dx_fr.x(), c.dx_fr.y(), c.dx_fr.z()};
    hw::Buffer b;
    const std::size_t n = hw::encode(m, b);
    if (lockstep_) return hw::net::send_all(fd_.get(), b.data(), n) ? HwStatus::kOk : HwStatus::kLost;
    const ssize_t k = ::send(fd_.get(), b.data(), n, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (k == static_cast<ssize_t>(n)) return HwStatus::kOk;
    if (k < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return HwStatus::kNoData;  // dropped, stream still whole
    if (k >= 0) return hw::net::send_all(fd_.get(), b.data() + k, n - static_cast<std::size_t>(k)) ? HwStatus::kOk : HwStatus::kLost;
    return HwStatus::kLost;
  }

 private:
  // Next frame: from the buffer, else from the socket (blocking if asked).
  HwStatus pull(hw::Frame& f, bool block) noexcept {
    for (;;) {
      const auto st = reader_.next(f);
      if (st == hw::FrameReader::Status::kFrame) return HwStatus::kOk;
      if (st != hw::FrameReader::Status::kNeedMore) return HwStatus::kError;
      ssize_t n = ::recv(fd_.get(), reader_.space(), reader_.space_size(), MSG_DONTWAIT);
      if (block && n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK) && spin_us_ > 0) {
        timespec t0{}, now{};
        ::clock_gettime(CLOCK_MONOTONIC, &t0);
        do {
          ::sched_yield();
          n = ::recv(fd_.get(), reader_.space(), reader_.space_size(), MSG_DONTWAIT);
          ::clock_gettime(CLOCK_MONOTONIC, &now);
        } while (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK) &&
                 (now.tv_sec - t0.tv_sec) * 1000000L + (now.tv_nsec - t0.tv_nsec) / 1000 <= spin_us_);
      }
      if (block && n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK))
        n = ::recv(fd_.get(), reader_.space(), reader_.space_size(), 0);
      if (n > 0) {
        reader_.commit(static_cast<std::size_t>(n));
        continue;
      }
      if (n == 0) return HwStatus::kLost;
      if (errno == EINTR) continue;
      if (!block && (errno == EAGAIN || errno == EWOULDBLOCK)) return HwStatus::kNoData;
      return HwStatus::kLost;
    }
  }

  std::string host_;
  int port_;
  std::string id_;
  int want_;
  int connect_ms_, lost_ms_, spin_us_;
  bool lockstep_ = true;
  hw::net::Fd fd_;
  hw::FrameReader reader_;
};

}  // namespace

std::unique_ptr<HardwareInterface> makeSimHardware(const std::string& host, int port, const std::string& robot_id,
                                                   int want_robot, int connect_timeout_ms, int lost_timeout_ms,
                                                   int spin_us) {
  if (port <= 0 || port > 65535) throw std::invalid_argument("simulator port out of range");
  return std::make_unique<SimHardware>(host, port, robot_id, want_robot, connect_timeout_ms, lost_timeout_ms, spin_us);
}

}  // namespace icart::robot_agent
