#include "icart/api/robot_protocol.hpp"

#include <cmath>
#include <limits>

#include "icart/api/crypto.hpp"
#include "icart/layout/car_mass.hpp"
#include "json_reader.hpp"

namespace icart::api::robot {
using detail::failed;
using detail::json;
using detail::Reader;
using detail::success;

namespace {
constexpr std::size_t kMaxSamples = 200000;

template <class... Ts>
struct Overloaded : Ts... {
  using Ts::operator()...;
};
template <class... Ts>
Overloaded(Ts...) -> Overloaded<Ts...>;

json pose_json(const Pose2& p) { return json{{"x", p.x}, {"y", p.y}, {"theta", p.theta}}; }

std::optional<Role> role_from(std::string_view s) {
  if (s == "leader") return Role::leader;
  if (s == "follower") return Role::follower;
  return std::nullopt;
}
/// A step's car: its size and mass, each finite and within what a job takes.
CarDims read_step_car(Reader& r, const json& c) {
  CarDims car;
  Reader cr(c, "car");
  if (cr.object({"length_m", "width_m", "mass_kg"})) {
    car.length_m = cr.num("length_m").value_or(0);
    car.width_m = cr.num("width_m").value_or(0);
    car.mass_kg = cr.num("mass_kg").value_or(0);
    if (!cr.bad() && !(car.length_m >= 2.0 && car.length_m <= 7.0 && car.width_m >= 1.0 && car.width_m <= 3.0))
      cr.fail(400, "invalid_value", "car", "length_m must be 2-7 m and width_m 1-3 m");
    if (!cr.bad() && !(car.mass_kg >= layout::kMinCarMassKg && car.mass_kg <= layout::kMaxCarMassKg))
      cr.fail(400, "invalid_value", "car.mass_kg", "must be between 500 and 3000 kg");
  }
  r.absorb(cr);
  return car;
}
std::optional<RobotMode> mode_from(std::string_view s) {
  for (auto m : {RobotMode::idle, RobotMode::busy, RobotMode::stopped, RobotMode::fault}) {
    if (to_string(m) == s) return m;
  }
  return std::nullopt;
}
}  // namespace

std::string_view to_string(Role r) { return r == Role::leader ? "leader" : "follower"; }

std::string_view to_string(StepKind k) {
  switch (k) {
    case StepKind::approach: return "approach";
    case StepKind::dock: return "dock";
    case StepKind::lift: return "lift";
    case StepKind::transport: return "transport";
    case StepKind::lower: return "lower";
    case StepKind::ret: return "return";
  }
  return "approach";
}
std::optional<StepKind> step_kind_from(std::string_view s) {
  for (auto k : {StepKind::approach, StepKind::dock, StepKind::lift, StepKind::transport,
                 StepKind::lower, StepKind::ret}) {
    if (to_string(k) == s) return k;
  }
  return std::nullopt;
}
std::string_view to_string(RobotMode m) {
  switch (m) {
    case RobotMode::idle: return "idle";
    case RobotMode::busy: return "busy";
    case RobotMode::stopped: return "stopped";
    case RobotMode::fault: return "fault";
  }
  return "idle";
}

std::string_view type_name(const Message& m) {
  return std::visit(
      Overloaded{[](const Hello&) { return std::string_view("hello"); },
                 [](const Challenge&) { return std::string_view("challenge"); },
                 [](const AuthResponse&) { return std::string_view("auth_response"); },
                 [](const AuthResult&) { return std::string_view("auth_result"); },
                 [](const Heartbeat&) { return std::string_view("heartbeat"); },
                 [](const HeartbeatAck&) { return std::string_view("heartbeat_ack"); },
                 [](const StateReport&) { return std::string_view("state"); },
                 [](const RoleAssign&) { return std::string_view("role_assign"); },
                 [](const StepAssign&) { return std::string_view("step_assign"); },
                 [](const StepProgress&) { return std::string_view("step_progress"); },
                 [](const StepCompleted&) { return std::string_view("step_completed"); },
                 [](const StepFailed&) { return std::string_view("step_failed"); },
                 [](const Stop&) { return std::string_view("stop"); },
                 [](const Stopped&) { return std::string_view("stopped"); },
                 [](const Telemetry&) { return std::string_view("telemetry"); }},
      m);
}

std::string encode(const Message& m) {
  json o = std::visit(
      Overloaded{
          [](const Hello& h) {
            return json{{"robot_id", h.robot_id},
                        {"protocol_version", h.protocol_version},
                        {"link_address", h.link_address}};
          },
          [](const Challenge& c) { return json{{"nonce", c.nonce}}; },
          [](const AuthResponse& a) { return json{{"mac", a.mac}}; },
          [](const AuthResult& a) {
            return json{{"ok", a.ok},
                        {"reason", a.reason},
                        {"heartbeat_interval_ms", a.heartbeat_interval_ms},
                        {"heartbeat_timeout_ms", a.heartbeat_timeout_ms}};
          },
          [](const Heartbeat& h) {
            json hb{{"seq", h.seq}};
            if (h.clock_s >= 0) hb["clock_s"] = h.clock_s;
            return hb;
          },
          [](const HeartbeatAck& h) { return json{{"seq", h.seq}}; },
          [](const StateReport& s) {
            json st{{"pose", pose_json(s.pose)},
                    {"mode", to_string(s.mode)},
                    {"lifted", s.lifted},
                    {"job_id", s.job_id},
                    {"step_id", s.step_id}};
            if (s.clock_s >= 0) st["clock_s"] = s.clock_s;
            return st;
          },
          [](const RoleAssign& r) {
            return json{{"job_id", r.job_id},
                        {"role", to_string(r.role)},
                        {"partner_id", r.partner_id},
                        {"partner_link_address", r.partner_link_address}};
          },
          [](const StepAssign& s) {
            // Samples as compact [t, x, y, theta, vx, vy, omega] arrays.
            json tr = json::array();
            for (const auto& p : s.trajectory) {
              tr.push_back(json::array({p.t, p.x, p.y, p.theta, p.vx, p.vy, p.omega}));
            }
            json sa{{"job_id", s.job_id},
                    {"step_id", s.step_id},
                    {"kind", to_string(s.kind)},
                    {"role", to_string(s.role)},
                    {"dock_offset", pose_json(s.dock_offset)},
                    {"trajectory", std::move(tr)}};
            if (s.start_s >= 0) sa["start_s"] = s.start_s;
            if (s.car.mass_kg > 0) {
              sa["car"] = json{{"length_m", s.car.length_m}, {"width_m", s.car.width_m}, {"mass_kg", s.car.mass_kg}};
            }
            return sa;
          },
          [](const StepProgress& s) {
            return json{{"job_id", s.job_id}, {"step_id", s.step_id}, {"fraction", s.fraction}};
          },
          [](const StepCompleted& s) {
            json sc{{"job_id", s.job_id}, {"step_id", s.step_id}};
            if (s.clock_s >= 0) sc["clock_s"] = s.clock_s;
            return sc;
          },
          [](const StepFailed& s) {
            return json{{"job_id", s.job_id}, {"step_id", s.step_id}, {"reason", s.reason}};
          },
          [](const Stop& s) { return json{{"job_id", s.job_id}, {"cause", s.cause}}; },
          [](const Stopped& s) { return json{{"job_id", s.job_id}, {"cause", s.cause}}; },
          [](const Telemetry& t) {
            json smp = json::array();
            for (const auto& p : t.samples) {
              smp.push_back(json::array({p.clock_s, p.fx, p.fy, p.mz, p.x, p.y, p.theta}));
            }
            return json{{"job_id", t.job_id},
                        {"step_id", t.step_id},
                        {"role", to_string(t.role)},
                        {"samples", std::move(smp)}};
          }},
      m);
  o["type"] = type_name(m);
  return detail::to_text(o);
}

Parsed<Message> decode(std::string_view payload) {
  ApiError err;
  auto jo = detail::parse_text(payload, err);
  if (!jo) return failed<Message>(err);
  const json& j = *jo;
  Reader r(j, "");
  if (!j.is_object()) {
    r.fail(400, "wrong_type", "", "message must be a JSON object");
    return failed<Message>(r.error());
  }
  const std::string type = r.str("type").value_or("");
  if (r.bad()) return failed<Message>(r.error());
  Message out;
  if (type == "hello") {
    if (!r.object({"type", "robot_id", "protocol_version", "link_address"})) return failed<Message>(r.error());
    Hello h;
    h.robot_id = r.str("robot_id").value_or("");
    h.protocol_version = static_cast<int>(r.integer("protocol_version").value_or(0));
    h.link_address = r.str("link_address", false).value_or("");
    if (!r.bad() && !valid_robot_id(h.robot_id)) {
      r.fail(400, "invalid_value", "robot_id", "must be 1-64 of the characters A-Z a-z 0-9 . _ -");
    }
    out = h;
  } else if (type == "challenge") {
    if (!r.object({"type", "nonce"})) return failed<Message>(r.error());
    out = Challenge{r.str("nonce").value_or("")};
  } else if (type == "auth_response") {
    if (!r.object({"type", "mac"})) return failed<Message>(r.error());
    out = AuthResponse{r.str("mac").value_or("")};
  } else if (type == "auth_result") {
    if (!r.object({"type", "ok", "reason", "heartbeat_interval_ms", "heartbeat_timeout_ms"})) {
      return failed<Message>(r.error());
    }
    AuthResult a;
    a.ok = r.boolean("ok").value_or(false);
    a.reason = r.str("reason", false).value_or("");
    a.heartbeat_interval_ms = static_cast<int>(r.integer("heartbeat_interval_ms", false).value_or(500));
    a.heartbeat_timeout_ms = static_cast<int>(r.integer("heartbeat_timeout_ms", false).value_or(2000));
    out = a;
  } else if (type == "heartbeat") {
    if (!r.object({"type", "seq", "clock_s"})) return failed<Message>(r.error());
    const auto seq = r.integer("seq").value_or(0);
    out = Heartbeat{seq, r.num("clock_s", false).value_or(-1)};
  } else if (type == "heartbeat_ack") {
    if (!r.object({"type", "seq"})) return failed<Message>(r.error());
    out = HeartbeatAck{r.integer("seq").value_or(0)};
  } else if (type == "state") {
    if (!r.object({"type", "pose", "mode", "lifted", "job_id", "step_id", "clock_s"})) {
      return failed<Message>(r.error());
    }
    StateReport s;
    if (const json* p = r.obj("pose")) {
      Reader pr(*p, "pose");
      if (pr.object({"x", "y", "theta"})) {
        s.pose.x = pr.num("x").value_or(0);
        s.pose.y = pr.num("y").value_or(0);
        s.pose.theta = pr.num("theta").value_or(0);
      }
      r.absorb(pr);
    }
    if (auto m = r.str("mode")) {
      if (auto mm = mode_from(*m)) s.mode = *mm;
      else r.fail(400, "invalid_value", "mode", "unknown robot mode");
    }
    s.lifted = r.boolean("lifted", false).value_or(false);
    s.job_id = r.integer("job_id", false).value_or(0);
    s.step_id = r.str("step_id", false).value_or("");
    s.clock_s = r.num("clock_s", false).value_or(-1);
    out = s;
  } else if (type == "role_assign") {
    if (!r.object({"type", "job_id", "role", "partner_id", "partner_link_address"})) {
      return failed<Message>(r.error());
    }
    RoleAssign a;
    a.job_id = r.integer("job_id").value_or(0);
    if (auto ro = r.str("role")) {
      if (auto rr = role_from(*ro)) a.role = *rr;
      else r.fail(400, "invalid_value", "role", "must be leader or follower");
    }
    a.partner_id = r.str("partner_id").value_or("");
    a.partner_link_address = r.str("partner_link_address", false).value_or("");
    out = a;
  } else if (type == "step_assign") {
    if (!r.object({"type", "job_id", "step_id", "kind", "role", "trajectory", "dock_offset", "start_s", "car"})) {
      return failed<Message>(r.error());
    }
    StepAssign s;
    s.job_id = r.integer("job_id").value_or(0);
    s.step_id = r.str("step_id").value_or("");
    s.start_s = r.num("start_s", false).value_or(-1);
    if (auto k = r.str("kind")) {
      if (auto kk = step_kind_from(*k)) s.kind = *kk;
      else r.fail(400, "invalid_value", "kind", "unknown step kind");
    }
    if (auto ro = r.str("role")) {
      if (auto rr = role_from(*ro)) s.role = *rr;
      else r.fail(400, "invalid_value", "role", "must be leader or follower");
    }
    if (const json* d = r.obj("dock_offset", false)) {
      Reader dr(*d, "dock_offset");
      if (dr.object({"x", "y", "theta"})) {
        s.dock_offset.x = dr.num("x").value_or(0);
        s.dock_offset.y = dr.num("y").value_or(0);
        s.dock_offset.theta = dr.num("theta").value_or(0);
      }
      r.absorb(dr);
    }
    if (const json* c = r.obj("car", false)) s.car = read_step_car(r, *c);
    if (const json* tr = r.arr("trajectory")) {
      if (tr->size() > kMaxSamples) {
        r.fail(400, "invalid_value", "trajectory", "too many samples");
      } else {
        s.trajectory.reserve(tr->size());
        double last_t = -std::numeric_limits<double>::infinity();
        for (std::size_t i = 0; i < tr->size() && !r.bad(); ++i) {
          const json& e = (*tr)[i];
          if (!e.is_array() || (e.size() != 4 && e.size() != 7)) {
            r.fail(400, "wrong_type", "trajectory[" + std::to_string(i) + "]",
                   "must be [t, x, y, theta] or [t, x, y, theta, vx, vy, omega]");
            break;
          }
          Sample smp;
          double* dst[7] = {&smp.t, &smp.x, &smp.y, &smp.theta, &smp.vx, &smp.vy, &smp.omega};
          for (std::size_t c = 0; c < e.size(); ++c) {
            if (!e[c].is_number() || !std::isfinite(e[c].get<double>())) {
              r.fail(400, "wrong_type", "trajectory[" + std::to_string(i) + "]",
                     "samples must be finite numbers");
              break;
            }
            *dst[c] = e[c].get<double>();
          }
          if (!r.bad() && smp.t < last_t) {
            r.fail(400, "invalid_value", "trajectory[" + std::to_string(i) + "]",
                   "sample times must not decrease");
          }
          last_t = smp.t;
          s.trajectory.push_back(smp);
        }
      }
    }
    out = std::move(s);
  } else if (type == "step_progress") {
    if (!r.object({"type", "job_id", "step_id", "fraction"})) return failed<Message>(r.error());
    StepProgress s;
    s.job_id = r.integer("job_id").value_or(0);
    s.step_id = r.str("step_id").value_or("");
    s.fraction = r.num("fraction").value_or(0);
    if (!r.bad() && (s.fraction < 0 || s.fraction > 1)) {
      r.fail(400, "invalid_value", "fraction", "must be within 0..1");
    }
    out = s;
  } else if (type == "step_completed") {
    if (!r.object({"type", "job_id", "step_id", "clock_s"})) return failed<Message>(r.error());
    out = StepCompleted{r.integer("job_id").value_or(0), r.str("step_id").value_or(""),
                        r.num("clock_s", false).value_or(-1)};
  } else if (type == "step_failed") {
    if (!r.object({"type", "job_id", "step_id", "reason"})) return failed<Message>(r.error());
    StepFailed s;
    s.job_id = r.integer("job_id").value_or(0);
    s.step_id = r.str("step_id").value_or("");
    s.reason = r.str("reason").value_or("");
    out = s;
  } else if (type == "stop" || type == "stopped") {
    if (!r.object({"type", "job_id", "cause"})) return failed<Message>(r.error());
    const auto job = r.integer("job_id", false).value_or(0);
    const auto cause = r.str("cause").value_or("");
    if (type == "stop") out = Stop{job, cause};
    else out = Stopped{job, cause};
  } else if (type == "telemetry") {
    if (!r.object({"type", "job_id", "step_id", "role", "samples"})) return failed<Message>(r.error());
    Telemetry t;
    t.job_id = r.integer("job_id").value_or(0);
    t.step_id = r.str("step_id").value_or("");
    if (auto ro = r.str("role")) {
      if (auto rr = role_from(*ro)) t.role = *rr;
      else r.fail(400, "invalid_value", "role", "must be leader or follower");
    }
    if (const json* arr = r.arr("samples")) {
      if (arr->size() > kMaxTelemetrySamples) {
        r.fail(400, "invalid_value", "samples", "too many samples");
      } else {
        t.samples.reserve(arr->size());
        double last = -std::numeric_limits<double>::infinity();
        for (std::size_t i = 0; i < arr->size() && !r.bad(); ++i) {
          const json& e = (*arr)[i];
          const std::string field = "samples[" + std::to_string(i) + "]";
          if (!e.is_array() || e.size() != 7) {
            r.fail(400, "wrong_type", field, "must be [clock_s, fx, fy, mz, x, y, theta]");
            break;
          }
          TelemetrySample smp;
          double* dst[7] = {&smp.clock_s, &smp.fx, &smp.fy, &smp.mz, &smp.x, &smp.y, &smp.theta};
          for (std::size_t c = 0; c < 7; ++c) {
            if (!e[c].is_number() || !std::isfinite(e[c].get<double>())) {
              r.fail(400, "wrong_type", field, "samples must be finite numbers");
              break;
            }
            *dst[c] = e[c].get<double>();
          }
          if (!r.bad() && (smp.clock_s < 0 || smp.clock_s < last)) {
            r.fail(400, "invalid_value", field, "clock_s must be >= 0 and not decrease");
          }
          last = smp.clock_s;
          t.samples.push_back(smp);
        }
      }
    }
    out = std::move(t);
  } else {
    r.fail(400, "invalid_value", "type", "unknown message type");
  }
  if (r.bad()) return failed<Message>(r.error());
  return success(std::move(out));
}

bool valid_robot_id(std::string_view id) noexcept {
  if (id.empty() || id.size() > 64) return false;
  for (const char c : id) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '.' ||
                    c == '_' || c == '-';
    if (!ok) return false;
  }
  return true;
}

std::string challenge_mac(std::string_view secret, std::string_view robot_id,
                          std::string_view nonce_hex) {
  std::string msg = "icart-robot-auth-v1|";
  msg.append(robot_id);
  msg.push_back('|');
  msg.append(nonce_hex);
  return hmac_sha256_hex(secret, msg);
}

}  // namespace icart::api::robot
