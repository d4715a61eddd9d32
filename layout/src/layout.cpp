#include "icart/layout/layout.hpp"
#include "icart/layout/car_mass.hpp"

#include <cmath>
#include <fstream>
#include <initializer_list>
#include <numbers>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "json_lines.hpp"

namespace icart::layout {
namespace {

using nlohmann::json;

std::string describe(const std::string& file, const std::vector<LayoutIssue>& issues) {
  std::ostringstream os;
  for (std::size_t k = 0; k < issues.size(); ++k) {
    const auto& is = issues[k];
    if (k) os << '\n';
    os << file;
    if (is.line > 0) os << ':' << is.line;
    os << ": ";
    if (!is.field.empty()) os << is.field << ": ";
    os << is.message;
  }
  return os.str();
}

// Thrown inside the reader; turned into a LayoutError with the line filled in.
struct ReadFailure {
  std::string field, message;
};

[[noreturn]] void fail(const std::string& field, const std::string& message) { throw ReadFailure{field, message}; }

std::string at(const std::string& path, const std::string& key) { return path.empty() ? key : path + "." + key; }
std::string at(const std::string& path, std::size_t i) { return path + "[" + std::to_string(i) + "]"; }

void only_keys(const json& j, const std::string& path, std::initializer_list<const char*> keys) {
  if (!j.is_object()) fail(path, "expected an object");
  for (const auto& [k, v] : j.items()) {
    bool known = false;
    for (const char* kk : keys) known = known || k == kk;
    if (!known) {
      std::string list;
      for (const char* kk : keys) list += std::string(list.empty() ? "" : ", ") + kk;
      fail(at(path, k), "unknown field (expected one of: " + list + ")");
    }
  }
}

const json& member(const json& j, const std::string& path, const char* key) {
  if (!j.is_object()) fail(path, "expected an object");
  auto it = j.find(key);
  if (it == j.end()) fail(at(path, key), "missing required field");
  return *it;
}

double number(const json& j, const std::string& path) {
  if (!j.is_number()) fail(path, "expected a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) fail(path, "expected a finite number");
  return v;
}

double number(const json& j, const std::string& path, const char* key) { return number(member(j, path, key), at(path, key)); }

double positive(const json& j, const std::string& path, const char* key) {
  const double v = number(j, path, key);
  if (!(v > 0)) fail(at(path, key), "must be > 0 (got " + std::to_string(v) + ")");
  return v;
}

double optional_number(const json& j, const std::string& path, const char* key, double dflt) {
  return j.contains(key) ? number(j, path, key) : dflt;
}

std::string text(const json& j, const std::string& path, const char* key) {
  const json& v = member(j, path, key);
  if (!v.is_string() || v.get<std::string>().empty()) fail(at(path, key), "expected a non-empty string");
  return v.get<std::string>();
}

Vec2 point(const json& j, const std::string& path) {
  if (!j.is_array() || j.size() != 2) fail(path, "expected [x, y]");
  return {number(j[0], at(path, 0)), number(j[1], at(path, 1))};
}

Pose2 pose(const json& j, const std::string& path) {
  only_keys(j, path, {"x", "y", "heading_deg"});
  return {number(j, path, "x"), number(j, path, "y"),
          wrap_angle(optional_number(j, path, "heading_deg", 0.0) * std::numbers::pi / 180.0)};
}

void size(const json& j, const std::string& path, double* length, double* width) {
  const Vec2 s = point(j, path);
  if (!(s.x > 0) || !(s.y > 0)) fail(path, "sizes must be > 0");
  *length = s.x;
  *width = s.y;
}

const json& array(const json& j, const std::string& path, const char* key, bool required) {
  static const json empty = json::array();
  if (!j.contains(key)) {
    if (required) fail(at(path, key), "missing required field");
    return empty;
  }
  const json& a = j.at(key);
  if (!a.is_array()) fail(at(path, key), "expected an array");
  return a;
}

Layout read(const json& doc) {
  Layout L;
  only_keys(doc, "", {"format", "name", "outline", "walls", "pillars", "no_go", "robot", "transport", "max_car",
                      "slots", "bays", "homes", "robots", "pairs"});
  if (text(doc, "", "format") != "icart-garage/1") fail("format", "unsupported format (expected \"icart-garage/1\")");
  L.name = text(doc, "", "name");

  const json& o = member(doc, "", "outline");
  only_keys(o, "outline", {"min", "max", "wall_thickness"});
  L.outline_min = point(member(o, "outline", "min"), "outline.min");
  L.outline_max = point(member(o, "outline", "max"), "outline.max");
  if (!(L.outline_max.x > L.outline_min.x) || !(L.outline_max.y > L.outline_min.y))
    fail("outline.max", "must be greater than outline.min in x and y");
  L.wall_thickness = o.contains("wall_thickness") ? positive(o, "outline", "wall_thickness") : 0.3;

  const json& walls = array(doc, "", "walls", false);
  for (std::size_t i = 0; i < walls.size(); ++i) {
    const std::string p = at("walls", i);
    only_keys(walls[i], p, {"from", "to", "thickness"});
    const Vec2 a = point(member(walls[i], p, "from"), at(p, "from"));
    const Vec2 b = point(member(walls[i], p, "to"), at(p, "to"));
    const double t = positive(walls[i], p, "thickness");
    const double len = std::hypot(b.x - a.x, b.y - a.y);
    if (!(len > 0)) fail(at(p, "to"), "wall has zero length");
    L.walls.push_back({{(a.x + b.x) / 2, (a.y + b.y) / 2, std::atan2(b.y - a.y, b.x - a.x)}, len + t, t});
  }
  const json& pillars = array(doc, "", "pillars", false);
  for (std::size_t i = 0; i < pillars.size(); ++i) {
    const std::string p = at("pillars", i);
    only_keys(pillars[i], p, {"center", "size", "heading_deg"});
    Box b;
    const Vec2 c = point(member(pillars[i], p, "center"), at(p, "center"));
    size(member(pillars[i], p, "size"), at(p, "size"), &b.length, &b.width);
    b.pose = {c.x, c.y, optional_number(pillars[i], p, "heading_deg", 0.0) * std::numbers::pi / 180.0};
    L.pillars.push_back(b);
  }
  const json& nogo = array(doc, "", "no_go", false);
  for (std::size_t i = 0; i < nogo.size(); ++i) {
    const std::string p = at("no_go", i);
    only_keys(nogo[i], p, {"min", "max", "reason"});
    const Vec2 a = point(member(nogo[i], p, "min"), at(p, "min"));
    const Vec2 b = point(member(nogo[i], p, "max"), at(p, "max"));
    if (!(b.x > a.x) || !(b.y > a.y)) fail(at(p, "max"), "must be greater than min in x and y");
    L.no_go.push_back({{(a.x + b.x) / 2, (a.y + b.y) / 2, 0.0}, b.x - a.x, b.y - a.y});
  }

  const json& r = member(doc, "", "robot");
  only_keys(r, "robot", {"length", "width", "dock_gap", "insertion", "max_speed", "max_accel", "max_yaw_rate",
                         "max_yaw_accel"});
  L.robot.length = positive(r, "robot", "length");
  L.robot.width = positive(r, "robot", "width");
  L.robot.dock_gap = number(r, "robot", "dock_gap");
  if (L.robot.dock_gap < 0) fail("robot.dock_gap", "must be >= 0");
  L.robot.insertion = positive(r, "robot", "insertion");
  L.robot.max_speed = positive(r, "robot", "max_speed");
  L.robot.max_accel = positive(r, "robot", "max_accel");
  L.robot.max_yaw_rate = positive(r, "robot", "max_yaw_rate");
  L.robot.max_yaw_accel = positive(r, "robot", "max_yaw_accel");

  const json& t = member(doc, "", "transport");
  only_keys(t, "transport", {"max_speed", "max_accel", "max_yaw_rate", "max_yaw_accel"});
  L.transport.max_speed = positive(t, "transport", "max_speed");
  L.transport.max_accel = positive(t, "transport", "max_accel");
  L.transport.max_yaw_rate = positive(t, "transport", "max_yaw_rate");
  L.transport.max_yaw_accel = positive(t, "transport", "max_yaw_accel");

  const json& c = member(doc, "", "max_car");
  only_keys(c, "max_car", {"length", "width", "wheelbase", "track", "mass_kg"});
  L.max_car.length = positive(c, "max_car", "length");
  L.max_car.width = positive(c, "max_car", "width");
  L.max_car.wheelbase = positive(c, "max_car", "wheelbase");
  L.max_car.track = positive(c, "max_car", "track");
  if (L.max_car.wheelbase >= L.max_car.length) fail("max_car.wheelbase", "must be shorter than the car");
  if (L.max_car.track >= L.max_car.width) fail("max_car.track", "must be narrower than the car");
  L.max_car.mass_kg = optional_number(c, "max_car", "mass_kg", kDefaultMaxCarMassKg);
  if (!(L.max_car.mass_kg >= kMinCarMassKg && L.max_car.mass_kg <= kMaxCarMassKg))
    fail("max_car.mass_kg", "must be between " + std::to_string(static_cast<int>(kMinCarMassKg)) + " and " +
                                std::to_string(static_cast<int>(kMaxCarMassKg)) + " kg");

  const json& slots = array(doc, "", "slots", true);
  for (std::size_t i = 0; i < slots.size(); ++i) {
    const std::string p = at("slots", i);
    only_keys(slots[i], p, {"id", "pose", "size"});
    Slot s;
    s.id = text(slots[i], p, "id");
    s.pose = pose(member(slots[i], p, "pose"), at(p, "pose"));
    size(member(slots[i], p, "size"), at(p, "size"), &s.length, &s.width);
    L.slots.push_back(s);
  }
  const json& bays = array(doc, "", "bays", true);
  for (std::size_t i = 0; i < bays.size(); ++i) {
    const std::string p = at("bays", i);
    only_keys(bays[i], p, {"id", "kind", "pose", "size"});
    Bay b;
    b.id = text(bays[i], p, "id");
    const std::string kind = text(bays[i], p, "kind");
    if (kind == "entry") b.kind = Bay::Kind::Entry;
    else if (kind == "exit") b.kind = Bay::Kind::Exit;
    else if (kind == "both") b.kind = Bay::Kind::Both;
    else fail(at(p, "kind"), "expected \"entry\", \"exit\" or \"both\"");
    b.pose = pose(member(bays[i], p, "pose"), at(p, "pose"));
    size(member(bays[i], p, "size"), at(p, "size"), &b.length, &b.width);
    L.bays.push_back(b);
  }
  const json& homes = array(doc, "", "homes", true);
  for (std::size_t i = 0; i < homes.size(); ++i) {
    const std::string p = at("homes", i);
    only_keys(homes[i], p, {"id", "pose"});
    L.homes.push_back({text(homes[i], p, "id"), pose(member(homes[i], p, "pose"), at(p, "pose"))});
  }
  const json& robots = array(doc, "", "robots", true);
  for (std::size_t i = 0; i < robots.size(); ++i) {
    const std::string p = at("robots", i);
    only_keys(robots[i], p, {"id", "home"});
    L.robots.push_back({text(robots[i], p, "id"), text(robots[i], p, "home")});
  }
  const json& pairs = array(doc, "", "pairs", true);
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const std::string p = at("pairs", i);
    only_keys(pairs[i], p, {"id", "robots"});
    RobotPair rp;
    rp.id = text(pairs[i], p, "id");
    const json& rr = member(pairs[i], p, "robots");
    if (!rr.is_array() || rr.size() != 2 || !rr[0].is_string() || !rr[1].is_string())
      fail(at(p, "robots"), "expected two robot ids");
    rp.robots[0] = rr[0].get<std::string>();
    rp.robots[1] = rr[1].get<std::string>();
    L.pairs.push_back(rp);
  }
  return L;
}

void add_lines(std::vector<LayoutIssue>& issues, const detail::JsonLines& lines) {
  for (auto& is : issues) is.line = lines.line_of(is.field);
}

}  // namespace

LayoutError::LayoutError(std::string file, std::vector<LayoutIssue> issues)
    : std::runtime_error(describe(file, issues)), file_(std::move(file)), issues_(std::move(issues)) {}

const Slot* Layout::find_slot(std::string_view id) const {
  for (const auto& s : slots)
    if (s.id == id) return &s;
  return nullptr;
}
const Bay* Layout::find_bay(std::string_view id) const {
  for (const auto& b : bays)
    if (b.id == id) return &b;
  return nullptr;
}
const Home* Layout::find_home(std::string_view id) const {
  for (const auto& h : homes)
    if (h.id == id) return &h;
  return nullptr;
}
Pose2 Layout::home_of(std::string_view robot_id) const {
  for (const auto& r : robots)
    if (r.id == robot_id) {
      if (const Home* h = find_home(r.home)) return h->pose;
    }
  throw std::out_of_range("no robot (or no home for robot) '" + std::string(robot_id) + "'");
}

std::vector<Box> Layout::static_obstacles() const {
  std::vector<Box> out;
  const double t = wall_thickness;
  const double w = outline_max.x - outline_min.x, h = outline_max.y - outline_min.y;
  const double cx = (outline_min.x + outline_max.x) / 2, cy = (outline_min.y + outline_max.y) / 2;
  out.push_back({{cx, outline_min.y - t / 2, 0}, w + 2 * t, t});
  out.push_back({{cx, outline_max.y + t / 2, 0}, w + 2 * t, t});
  out.push_back({{outline_min.x - t / 2, cy, 0}, t, h + 2 * t});
  out.push_back({{outline_max.x + t / 2, cy, 0}, t, h + 2 * t});
  out.insert(out.end(), walls.begin(), walls.end());
  out.insert(out.end(), pillars.begin(), pillars.end());
  out.insert(out.end(), no_go.begin(), no_go.end());
  return out;
}

Layout parse_layout(std::string_view json_text, std::string_view source) {
  const std::string file(source);
  json doc;
  try {
    doc = json::parse(json_text.begin(), json_text.end());
  } catch (const json::parse_error& e) {
    // Byte position -> line.
    int line = 1;
    for (std::size_t k = 0; k < e.byte && k < json_text.size(); ++k) line += json_text[k] == '\n';
    std::string msg = e.what();
    if (auto p = msg.find("syntax error"); p != std::string::npos) msg = msg.substr(p);
    throw LayoutError(file, {{"", line, "invalid JSON: " + msg}});
  } catch (const json::exception& e) {
    // e.g. out_of_range 406 "number overflow parsing '1e999'": no byte position; find the
    // literal it quotes to name the line.
    std::string msg = e.what();
    int line = 0;
    const auto q0 = msg.find("parsing '");
    if (q0 != std::string::npos) {
      const auto q1 = msg.find('\'', q0 + 9);
      const std::string lit = msg.substr(q0 + 9, q1 == std::string::npos ? std::string::npos : q1 - q0 - 9);
      if (const auto p = json_text.find(lit); !lit.empty() && p != std::string_view::npos) {
        line = 1;
        for (std::size_t k = 0; k < p; ++k) line += json_text[k] == '\n';
      }
    }
    if (auto p = msg.find("] "); p != std::string::npos) msg = msg.substr(p + 2);
    throw LayoutError(file, {{"", line, "invalid JSON: " + msg}});
  }
  const detail::JsonLines lines(json_text);
  Layout L;
  try {
    L = read(doc);
  } catch (const ReadFailure& f) {
    std::vector<LayoutIssue> issues{{f.field, 0, f.message}};
    add_lines(issues, lines);
    throw LayoutError(file, std::move(issues));
  }
  L.source = file;
  auto issues = validate_layout(L);
  if (!issues.empty()) {
    add_lines(issues, lines);
    throw LayoutError(file, std::move(issues));
  }
  return L;
}

Layout load_layout(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw LayoutError(path, {{"", 0, "cannot open file"}});
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_layout(ss.str(), path);
}

CarSpec car_of_size(const CarSpec& max_car, double length, double width, double mass_kg) {
  return {length, width, max_car.wheelbase * length / max_car.length, max_car.track * width / max_car.width, mass_kg};
}

Box robot_box(const RobotSpec& robot, const Pose2& pose) { return {pose, robot.length, robot.width}; }
Box car_box(const CarSpec& car, const Pose2& pose) { return {pose, car.length, car.width}; }
double dock_offset(const RobotSpec& robot, const CarSpec& car) { return car.width / 2 + robot.dock_gap + robot.width / 2; }
Box assembly_box(const RobotSpec& robot, const CarSpec& car, const Pose2& car_pose) {
  return {car_pose, std::max(car.length, robot.length), car.width + 2 * (robot.dock_gap + robot.width)};
}
std::array<Box, 3> assembly_parts(const RobotSpec& robot, const CarSpec& car, const Pose2& car_pose) {
  return {car_box(car, car_pose), robot_box(robot, docked_pose(robot, car, car_pose, +1)),
          robot_box(robot, docked_pose(robot, car, car_pose, -1))};
}
Pose2 docked_pose(const RobotSpec& robot, const CarSpec& car, const Pose2& car_pose, int side) {
  return compose(car_pose, {0, side * dock_offset(robot, car), 0});
}
double assembly_radius(const RobotSpec& robot, const CarSpec& car) {
  return std::max(std::hypot(car.length / 2, car.width / 2),
                  std::hypot(robot.length / 2, dock_offset(robot, car) + robot.width / 2));
}

}  // namespace icart::layout
