#include "icart/api/messages.hpp"

#include <algorithm>
#include <array>
#include <cctype>

#include "icart/layout/car_mass.hpp"
#include "json_reader.hpp"

namespace icart::api {
using detail::failed;
using detail::json;
using detail::Reader;
using detail::success;
using detail::to_text;

namespace {
constexpr std::array<std::string_view, 11> kStateNames = {
    "queued", "planning", "approaching", "docking", "lifting", "transporting",
    "lowering", "returning", "done", "failed", "cancelled"};

// Plate: 1..16 characters of A-Z, 0-9, '-' and ' ' (no leading/trailing space).
bool valid_plate(const std::string& p) {
  if (p.empty() || p.size() > 16 || p.front() == ' ' || p.back() == ' ') return false;
  return std::all_of(p.begin(), p.end(), [](char c) {
    return (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' || c == ' ';
  });
}
bool valid_id(const std::string& s) {
  if (s.empty() || s.size() > 64) return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.';
  });
}

json pose_json(const Pose2& p) { return json{{"x", p.x}, {"y", p.y}, {"theta", p.theta}}; }
Pose2 read_pose(Reader& r, const char* key) {
  Pose2 p;
  if (const json* v = r.obj(key, false)) {
    Reader pr(*v, r.sub(key));
    p.x = pr.num("x").value_or(0);
    p.y = pr.num("y").value_or(0);
    p.theta = pr.num("theta").value_or(0);
    r.absorb(pr);
  }
  return p;
}
json car_json(const CarDims& c) {
  json o{{"length_m", c.length_m}, {"width_m", c.width_m}};
  if (c.mass_kg > 0) o["mass_kg"] = c.mass_kg;
  return o;
}
/// The car of a job or vehicle view (mass_kg optional: views of jobs made
/// before masses were recorded have none).
CarDims read_car(Reader& r) {
  CarDims car;
  if (const json* c = r.obj("car", false)) {
    Reader cr(*c, r.sub("car"));
    car.length_m = cr.num("length_m").value_or(0);
    car.width_m = cr.num("width_m").value_or(0);
    car.mass_kg = cr.num("mass_kg", false).value_or(0);
    r.absorb(cr);
  }
  return car;
}

json job_json(const JobView& j) {
  json o{{"id", j.id},
         {"kind", to_string(j.kind)},
         {"plate", j.plate},
         {"state", to_string(j.state)},
         {"reason", j.reason},
         {"bay", j.bay},
         {"slot", j.slot},
         {"leader", j.leader},
         {"follower", j.follower},
         {"progress", j.progress},
         {"created_ms", j.created_ms},
         {"updated_ms", j.updated_ms}};
  if (j.kind == JobKind::park || j.car.length_m > 0) o["car"] = car_json(j.car);
  return o;
}

JobView read_job(Reader& r) {
  JobView j;
  j.id = r.integer("id").value_or(0);
  if (auto k = r.str("kind")) {
    if (auto kk = job_kind_from(*k)) j.kind = *kk;
    else r.fail(400, "invalid_value", r.sub("kind"), "unknown job kind");
  }
  j.plate = r.str("plate").value_or("");
  if (auto s = r.str("state")) {
    if (auto ss = job_state_from(*s)) j.state = *ss;
    else r.fail(400, "invalid_value", r.sub("state"), "unknown job state");
  }
  j.reason = r.str("reason", false).value_or("");
  j.bay = r.str("bay", false).value_or("");
  j.slot = r.str("slot", false).value_or("");
  j.leader = r.str("leader", false).value_or("");
  j.follower = r.str("follower", false).value_or("");
  j.progress = r.num("progress", false).value_or(0);
  j.created_ms = r.integer("created_ms", false).value_or(0);
  j.updated_ms = r.integer("updated_ms", false).value_or(0);
  j.car = read_car(r);
  return j;
}

json robot_json(const RobotView& r) {
  return json{{"id", r.id},         {"status", to_string(r.status)}, {"pose", pose_json(r.pose)},
              {"job_id", r.job_id}, {"role", r.role},               {"last_seen_ms", r.last_seen_ms}};
}
RobotView read_robot(Reader& r) {
  RobotView v;
  v.id = r.str("id").value_or("");
  const std::string st = r.str("status").value_or("offline");
  for (auto s : {RobotStatus::offline, RobotStatus::idle, RobotStatus::busy, RobotStatus::stopped,
                 RobotStatus::dead}) {
    if (to_string(s) == st) v.status = s;
  }
  v.pose = read_pose(r, "pose");
  v.job_id = r.integer("job_id", false).value_or(0);
  v.role = r.str("role", false).value_or("");
  v.last_seen_ms = r.integer("last_seen_ms", false).value_or(0);
  return v;
}

template <class T, class F>
Parsed<T> parse_with(std::string_view text, F&& f) {
  ApiError err;
  auto j = detail::parse_text(text, err);
  if (!j) return failed<T>(err);
  Reader r(*j, "");
  T v = f(r);
  if (r.bad()) return failed<T>(r.error());
  return success(std::move(v));
}
}  // namespace

namespace {
/// What a UTF-8 lead byte starts: the sequence's length (0: not a lead
/// byte) and the range its second byte must lie in.
struct Utf8Lead {
  std::size_t length;
  unsigned char lo, hi;
};
Utf8Lead utf8_lead(unsigned char c) {
  if (c < 0x80) return {1, 0, 0};
  if (c >= 0xC2 && c <= 0xDF) return {2, 0x80, 0xBF};
  if (c == 0xE0) return {3, 0xA0, 0xBF};  // no overlong form
  if (c == 0xED) return {3, 0x80, 0x9F};  // no surrogate
  if (c >= 0xE1 && c <= 0xEF) return {3, 0x80, 0xBF};
  if (c == 0xF0) return {4, 0x90, 0xBF};  // no overlong form
  if (c >= 0xF1 && c <= 0xF3) return {4, 0x80, 0xBF};
  if (c == 0xF4) return {4, 0x80, 0x8F};  // up to U+10FFFF
  return {0, 0, 0};
}
/// Length of the UTF-8 sequence at s[i] (1-4), 0 if it is not well formed.
std::size_t utf8_sequence_length(std::string_view s, std::size_t i) {
  const Utf8Lead lead = utf8_lead(static_cast<unsigned char>(s[i]));
  if (lead.length <= 1) return lead.length;  // ASCII, or not a lead byte
  if (s.size() - i < lead.length) return 0;
  for (std::size_t k = 1; k < lead.length; ++k) {
    const auto b = static_cast<unsigned char>(s[i + k]);
    if (b < (k == 1 ? lead.lo : 0x80) || b > (k == 1 ? lead.hi : 0xBF)) return 0;
  }
  return lead.length;
}
}  // namespace

bool valid_utf8(std::string_view s) {
  for (std::size_t i = 0; i < s.size();) {
    const std::size_t n = utf8_sequence_length(s, i);
    if (n == 0) return false;
    i += n;
  }
  return true;
}

std::string_view to_string(JobKind k) { return k == JobKind::park ? "park" : "retrieve"; }
std::string_view to_string(JobState s) { return kStateNames[static_cast<std::size_t>(s)]; }
std::optional<JobKind> job_kind_from(std::string_view s) {
  if (s == "park") return JobKind::park;
  if (s == "retrieve") return JobKind::retrieve;
  return std::nullopt;
}
std::optional<JobState> job_state_from(std::string_view s) {
  for (std::size_t i = 0; i < kStateNames.size(); ++i) {
    if (kStateNames[i] == s) return static_cast<JobState>(i);
  }
  return std::nullopt;
}
bool is_terminal(JobState s) {
  return s == JobState::done || s == JobState::failed || s == JobState::cancelled;
}
bool car_is_carried(JobState s) {
  return s == JobState::lifting || s == JobState::transporting || s == JobState::lowering;
}
JobState next_normal_state(JobState s) {
  switch (s) {
    case JobState::queued: return JobState::planning;
    case JobState::planning: return JobState::approaching;
    case JobState::approaching: return JobState::docking;
    case JobState::docking: return JobState::lifting;
    case JobState::lifting: return JobState::transporting;
    case JobState::transporting: return JobState::lowering;
    case JobState::lowering: return JobState::returning;
    case JobState::returning: return JobState::done;
    default: return s;
  }
}
bool is_valid_transition(JobState from, JobState to) {
  if (is_terminal(from)) return false;
  if (to == JobState::failed || to == JobState::cancelled) return true;
  if (to == next_normal_state(from) && to != from) return true;
  // Back to the queue before the car is touched (re-plan).
  return to == JobState::queued && (from == JobState::planning || from == JobState::approaching);
}

Parsed<JobRequest> decode_job_request(std::string_view text) {
  ApiError err;
  auto j = detail::parse_text(text, err);
  if (!j) return failed<JobRequest>(err);
  Reader r(*j, "");
  if (!r.object({"kind", "plate", "car", "entry_bay", "exit_bay", "slot"})) {
    return failed<JobRequest>(r.error());
  }
  JobRequest q;
  const auto kind = r.str("kind");
  if (r.bad()) return failed<JobRequest>(r.error());
  const auto k = job_kind_from(*kind);
  if (!k) {
    r.fail(400, "invalid_value", "kind", "must be \"park\" or \"retrieve\"");
    return failed<JobRequest>(r.error());
  }
  q.kind = *k;
  q.plate = r.str("plate").value_or("");
  if (!r.bad() && !valid_plate(q.plate)) {
    r.fail(400, "invalid_value", "plate",
           "must be 1-16 characters of A-Z, 0-9, '-' or inner spaces");
  }
  if (q.kind == JobKind::park) {
    if (!r.bad() && j->contains("exit_bay")) {
      r.fail(400, "unknown_field", "exit_bay", "a park job takes entry_bay, not exit_bay");
    }
    q.bay = r.str("entry_bay").value_or("");
    if (!r.bad() && !valid_id(q.bay)) r.fail(400, "invalid_value", "entry_bay", "not a valid bay id");
    if (const json* c = r.obj("car")) {
      Reader cr(*c, "car");
      if (cr.object({"length_m", "width_m", "mass_kg"})) {
        q.car.length_m = cr.num("length_m").value_or(0);
        q.car.width_m = cr.num("width_m").value_or(0);
        q.car.mass_kg = cr.num("mass_kg", false).value_or(0);
        if (!cr.bad() && (q.car.length_m < 2.0 || q.car.length_m > 7.0)) {
          cr.fail(400, "invalid_value", "car.length_m", "must be between 2 and 7 m");
        }
        if (!cr.bad() && (q.car.width_m < 1.0 || q.car.width_m > 3.0)) {
          cr.fail(400, "invalid_value", "car.width_m", "must be between 1 and 3 m");
        }
        if (!cr.bad() && c->contains("mass_kg") &&
            !(q.car.mass_kg >= layout::kMinCarMassKg && q.car.mass_kg <= layout::kMaxCarMassKg)) {
          cr.fail(400, "invalid_value", "car.mass_kg", "must be between 500 and 3000 kg");
        }
      }
      r.absorb(cr);
    }
    if (auto s = r.str("slot", false)) {
      q.slot = *s;
      if (!valid_id(*s)) r.fail(400, "invalid_value", "slot", "not a valid slot id");
    }
  } else {
    for (const char* f : {"car", "entry_bay", "slot"}) {
      if (!r.bad() && j->contains(f)) {
        r.fail(400, "unknown_field", f, "a retrieve job takes only plate and exit_bay");
      }
    }
    q.bay = r.str("exit_bay").value_or("");
    if (!r.bad() && !valid_id(q.bay)) r.fail(400, "invalid_value", "exit_bay", "not a valid bay id");
  }
  if (r.bad()) return failed<JobRequest>(r.error());
  return success(std::move(q));
}

std::string encode(const JobRequest& q) {
  json o{{"kind", to_string(q.kind)}, {"plate", q.plate}};
  if (q.kind == JobKind::park) {
    o["entry_bay"] = q.bay;
    o["car"] = car_json(q.car);
    if (q.slot) o["slot"] = *q.slot;
  } else {
    o["exit_bay"] = q.bay;
  }
  return to_text(o);
}

std::string encode(const JobView& j) { return to_text(job_json(j)); }
Parsed<JobView> decode_job_view(std::string_view text) {
  return parse_with<JobView>(text, [](Reader& r) { return read_job(r); });
}

std::string encode(const JobDetail& d) {
  json o = job_json(d.job);
  json ev = json::array();
  for (const auto& e : d.events) {
    ev.push_back(json{{"seq", e.seq},
                      {"from", e.from ? json(to_string(*e.from)) : json(nullptr)},
                      {"to", to_string(e.to)},
                      {"reason", e.reason},
                      {"at_ms", e.at_ms}});
  }
  o["events"] = std::move(ev);
  return to_text(o);
}
Parsed<JobDetail> decode_job_detail(std::string_view text) {
  return parse_with<JobDetail>(text, [](Reader& r) {
    JobDetail d;
    d.job = read_job(r);
    if (const json* ev = r.arr("events", false)) {
      for (std::size_t i = 0; i < ev->size(); ++i) {
        Reader er((*ev)[i], r.index(i));
        JobEventView e;
        e.job_id = d.job.id;
        e.seq = er.integer("seq").value_or(0);
        if (auto f = er.str("from", false)) e.from = job_state_from(*f);
        e.to = job_state_from(er.str("to").value_or("")).value_or(JobState::queued);
        e.reason = er.str("reason", false).value_or("");
        e.at_ms = er.integer("at_ms", false).value_or(0);
        r.absorb(er);
        d.events.push_back(std::move(e));
      }
    }
    return d;
  });
}

std::string encode(const JobPage& p) {
  json arr = json::array();
  for (const auto& j : p.jobs) arr.push_back(job_json(j));
  return to_text(json{{"jobs", std::move(arr)},
                      {"next_cursor", p.next_cursor ? json(*p.next_cursor) : json(nullptr)}});
}
Parsed<JobPage> decode_job_page(std::string_view text) {
  return parse_with<JobPage>(text, [](Reader& r) {
    JobPage p;
    if (const json* arr = r.arr("jobs")) {
      for (std::size_t i = 0; i < arr->size(); ++i) {
        Reader jr((*arr)[i], r.index(i));
        p.jobs.push_back(read_job(jr));
        r.absorb(jr);
      }
    }
    p.next_cursor = r.integer("next_cursor", false);
    return p;
  });
}

std::string_view to_string(SlotState s) {
  switch (s) {
    case SlotState::free: return "free";
    case SlotState::reserved: return "reserved";
    case SlotState::occupied: return "occupied";
  }
  return "free";
}

std::string encode_slots(const std::vector<SlotView>& slots) {
  json arr = json::array();
  for (const auto& s : slots) {
    arr.push_back(json{{"id", s.id},
                       {"pose", pose_json(s.pose)},
                       {"length_m", s.length_m},
                       {"width_m", s.width_m},
                       {"state", to_string(s.state)},
                       {"plate", s.plate}});
  }
  return to_text(json{{"slots", std::move(arr)}});
}
Parsed<std::vector<SlotView>> decode_slots(std::string_view text) {
  return parse_with<std::vector<SlotView>>(text, [](Reader& r) {
    std::vector<SlotView> out;
    if (const json* arr = r.arr("slots")) {
      for (std::size_t i = 0; i < arr->size(); ++i) {
        Reader sr((*arr)[i], r.index(i));
        SlotView s;
        s.id = sr.str("id").value_or("");
        s.pose = read_pose(sr, "pose");
        s.length_m = sr.num("length_m").value_or(0);
        s.width_m = sr.num("width_m").value_or(0);
        const std::string st = sr.str("state").value_or("free");
        s.state = st == "occupied" ? SlotState::occupied
                  : st == "reserved" ? SlotState::reserved
                                     : SlotState::free;
        s.plate = sr.str("plate", false).value_or("");
        r.absorb(sr);
        out.push_back(std::move(s));
      }
    }
    return out;
  });
}

std::string_view to_string(VehicleState s) {
  switch (s) {
    case VehicleState::parking: return "parking";
    case VehicleState::parked: return "parked";
    case VehicleState::retrieving: return "retrieving";
    case VehicleState::retrieved: return "retrieved";
    case VehicleState::stranded: return "stranded";
  }
  return "parking";
}
std::optional<VehicleState> vehicle_state_from(std::string_view s) {
  for (auto v : {VehicleState::parking, VehicleState::parked, VehicleState::retrieving,
                 VehicleState::retrieved, VehicleState::stranded}) {
    if (to_string(v) == s) return v;
  }
  return std::nullopt;
}

std::string encode(const VehicleView& v) {
  json j{{"plate", v.plate},   {"state", to_string(v.state)}, {"slot", v.slot},
         {"car", car_json(v.car)}, {"job_id", v.job_id},    {"updated_ms", v.updated_ms}};
  if (v.position) j["position"] = pose_json(*v.position);
  return to_text(j);
}
Parsed<VehicleView> decode_vehicle(std::string_view text) {
  return parse_with<VehicleView>(text, [](Reader& r) {
    VehicleView v;
    v.plate = r.str("plate").value_or("");
    v.state = vehicle_state_from(r.str("state").value_or("")).value_or(VehicleState::parking);
    v.slot = r.str("slot", false).value_or("");
    v.car = read_car(r);
    v.job_id = r.integer("job_id", false).value_or(0);
    v.updated_ms = r.integer("updated_ms", false).value_or(0);
    if (r.obj("position", false)) v.position = read_pose(r, "position");
    return v;
  });
}

std::string_view to_string(RobotStatus s) {
  switch (s) {
    case RobotStatus::offline: return "offline";
    case RobotStatus::idle: return "idle";
    case RobotStatus::busy: return "busy";
    case RobotStatus::stopped: return "stopped";
    case RobotStatus::dead: return "dead";
  }
  return "offline";
}

std::string encode_robots(const std::vector<RobotView>& robots) {
  json arr = json::array();
  for (const auto& r : robots) arr.push_back(robot_json(r));
  return to_text(json{{"robots", std::move(arr)}});
}
Parsed<std::vector<RobotView>> decode_robots(std::string_view text) {
  return parse_with<std::vector<RobotView>>(text, [](Reader& r) {
    std::vector<RobotView> out;
    if (const json* arr = r.arr("robots")) {
      for (std::size_t i = 0; i < arr->size(); ++i) {
        Reader rr((*arr)[i], r.index(i));
        out.push_back(read_robot(rr));
        r.absorb(rr);
      }
    }
    return out;
  });
}

namespace {
json box_json(const BoxView& b) {
  return json{{"pose", pose_json(b.pose)}, {"length_m", b.length_m}, {"width_m", b.width_m}};
}
std::vector<BoxView> read_boxes(Reader& r, const char* key) {
  std::vector<BoxView> out;
  if (const json* arr = r.arr(key, false)) {
    for (std::size_t i = 0; i < arr->size() && !r.bad(); ++i) {
      Reader br((*arr)[i], std::string(key) + "[" + std::to_string(i) + "]");
      BoxView b;
      b.pose = read_pose(br, "pose");
      b.length_m = br.num("length_m").value_or(0);
      b.width_m = br.num("width_m").value_or(0);
      r.absorb(br);
      out.push_back(b);
    }
  }
  return out;
}
}  // namespace

std::string encode(const GarageView& g) {
  json bays = json::array();
  for (const auto& b : g.bays) {
    bays.push_back(json{{"id", b.id},
                        {"kind", b.kind},
                        {"pose", pose_json(b.pose)},
                        {"length_m", b.length_m},
                        {"width_m", b.width_m}});
  }
  auto boxes = [](const std::vector<BoxView>& v) {
    json a = json::array();
    for (const auto& b : v) a.push_back(box_json(b));
    return a;
  };
  json homes = json::array();
  for (const auto& h : g.homes) homes.push_back(json{{"id", h.id}, {"pose", pose_json(h.pose)}});
  return to_text(json{{"name", g.name},
              {"width_m", g.width_m},
              {"length_m", g.length_m},
              {"bays", std::move(bays)},
              {"slots", g.slots},
              {"free_slots", g.free_slots},
              {"occupied_slots", g.occupied_slots},
              {"robots", g.robots},
              {"outline",
               {{"min", json::array({g.outline_min_x, g.outline_min_y})},
                {"max", json::array({g.outline_max_x, g.outline_max_y})},
                {"wall_thickness_m", g.wall_thickness_m}}},
              {"walls", boxes(g.walls)},
              {"pillars", boxes(g.pillars)},
              {"no_go", boxes(g.no_go)},
              {"homes", std::move(homes)},
              {"robot_size", {{"length_m", g.robot_length_m}, {"width_m", g.robot_width_m}}}});
}
Parsed<GarageView> decode_garage(std::string_view text) {
  return parse_with<GarageView>(text, [](Reader& r) {
    GarageView g;
    g.name = r.str("name").value_or("");
    g.width_m = r.num("width_m", false).value_or(0);
    g.length_m = r.num("length_m", false).value_or(0);
    if (const json* arr = r.arr("bays", false)) {
      for (std::size_t i = 0; i < arr->size(); ++i) {
        Reader br((*arr)[i], r.index(i));
        BayView b;
        b.id = br.str("id").value_or("");
        b.kind = br.str("kind").value_or("");
        b.pose = read_pose(br, "pose");
        b.length_m = br.num("length_m", false).value_or(0);
        b.width_m = br.num("width_m", false).value_or(0);
        r.absorb(br);
        g.bays.push_back(std::move(b));
      }
    }
    g.slots = static_cast<std::size_t>(r.integer("slots", false).value_or(0));
    g.free_slots = static_cast<std::size_t>(r.integer("free_slots", false).value_or(0));
    g.occupied_slots = static_cast<std::size_t>(r.integer("occupied_slots", false).value_or(0));
    g.robots = static_cast<std::size_t>(r.integer("robots", false).value_or(0));
    if (const json* o = r.obj("outline", false)) {
      const auto* mn = o->contains("min") ? &(*o)["min"] : nullptr;
      const auto* mx = o->contains("max") ? &(*o)["max"] : nullptr;
      auto pt = [&](const json* a, double& x, double& y, const char* which) {
        if (!a) return;
        if (!a->is_array() || a->size() != 2 || !(*a)[0].is_number() || !(*a)[1].is_number()) {
          r.fail(400, "wrong_type", std::string("outline.") + which, "must be [x, y]");
          return;
        }
        x = (*a)[0].get<double>();
        y = (*a)[1].get<double>();
      };
      pt(mn, g.outline_min_x, g.outline_min_y, "min");
      pt(mx, g.outline_max_x, g.outline_max_y, "max");
      Reader orr(*o, "outline");
      g.wall_thickness_m = orr.num("wall_thickness_m", false).value_or(0);
      r.absorb(orr);
    }
    g.walls = read_boxes(r, "walls");
    g.pillars = read_boxes(r, "pillars");
    g.no_go = read_boxes(r, "no_go");
    if (const json* arr = r.arr("homes", false)) {
      for (std::size_t i = 0; i < arr->size() && !r.bad(); ++i) {
        Reader hr((*arr)[i], "homes[" + std::to_string(i) + "]");
        HomeView h;
        h.id = hr.str("id").value_or("");
        h.pose = read_pose(hr, "pose");
        r.absorb(hr);
        g.homes.push_back(std::move(h));
      }
    }
    if (const json* rs = r.obj("robot_size", false)) {
      Reader sr(*rs, "robot_size");
      g.robot_length_m = sr.num("length_m", false).value_or(0);
      g.robot_width_m = sr.num("width_m", false).value_or(0);
      r.absorb(sr);
    }
    return g;
  });
}

std::string encode(const ApiError& e) {
  return to_text(json{{"error", {{"code", e.code}, {"field", e.field}, {"message", e.message}}}});
}
Parsed<ApiError> decode_error(std::string_view text) {
  return parse_with<ApiError>(text, [](Reader& r) {
    ApiError e;
    if (const json* o = r.obj("error")) {
      Reader er(*o, "error");
      e.code = er.str("code").value_or("");
      e.field = er.str("field", false).value_or("");
      e.message = er.str("message", false).value_or("");
      r.absorb(er);
    }
    return e;
  });
}

std::string encode(const ChangeEvent& e) {
  json o{{"type", e.type}};
  if (e.job) o["job"] = job_json(*e.job);
  if (e.robot) o["robot"] = robot_json(*e.robot);
  return to_text(o);
}
Parsed<ChangeEvent> decode_change_event(std::string_view text) {
  return parse_with<ChangeEvent>(text, [](Reader& r) {
    ChangeEvent e;
    e.type = r.str("type").value_or("");
    if (const json* j = r.obj("job", false)) {
      Reader jr(*j, "job");
      e.job = read_job(jr);
      r.absorb(jr);
    }
    if (const json* j = r.obj("robot", false)) {
      Reader rr(*j, "robot");
      e.robot = read_robot(rr);
      r.absorb(rr);
    }
    return e;
  });
}

Parsed<LineRequest> decode_line_request(std::string_view line) {
  ApiError err;
  auto j = detail::parse_text(line, err);
  if (!j) return failed<LineRequest>(err);
  Reader r(*j, "");
  if (!r.object({"id", "token", "method", "path", "body"})) return failed<LineRequest>(r.error());
  LineRequest q;
  if (auto it = j->find("id"); it != j->end()) q.id_json = to_text(*it);
  q.token = r.str("token", false).value_or("");
  q.method = r.str("method").value_or("");
  q.path = r.str("path").value_or("");
  if (!r.bad() && q.method != "GET" && q.method != "POST") {
    r.fail(400, "invalid_value", "method", "must be GET or POST");
  }
  if (auto it = j->find("body"); !r.bad() && it != j->end() && !it->is_null()) {
    q.body = to_text(*it);
  }
  if (r.bad()) return failed<LineRequest>(r.error());
  return success(std::move(q));
}

std::string line_request_id(std::string_view line) {
  ApiError ignored;
  const auto j = detail::parse_text(line, ignored);
  if (!j || !j->is_object()) return "null";
  const auto it = j->find("id");
  return it == j->end() ? "null" : to_text(*it);
}

std::string encode_line_request(const LineRequest& q) {
  json o{{"token", q.token}, {"method", q.method}, {"path", q.path}};
  o["id"] = json::parse(q.id_json, nullptr, false);
  if (!q.body.empty()) o["body"] = json::parse(q.body, nullptr, false);
  return to_text(o);
}

std::string encode_line_response(const LineResponse& r) {
  json o{{"status", r.status}};
  json id = json::parse(r.id_json, nullptr, false);
  o["id"] = id.is_discarded() ? json(nullptr) : id;
  json body = r.body.empty() ? json::object() : json::parse(r.body, nullptr, false);
  o["body"] = body.is_discarded() ? json(r.body) : body;
  return to_text(o);
}
Parsed<LineResponse> decode_line_response(std::string_view line) {
  return parse_with<LineResponse>(line, [](Reader& r) {
    LineResponse p;
    p.status = static_cast<int>(r.integer("status").value_or(0));
    if (auto it = r.value().find("id"); it != r.value().end()) p.id_json = to_text(*it);
    if (auto it = r.value().find("body"); it != r.value().end()) p.body = to_text(*it);
    return p;
  });
}

}  // namespace icart::api
