// Semantic checks of a garage layout: references, geometry, robot gaps, aisle room.
#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <sstream>

#include "icart/layout/layout.hpp"

namespace icart::layout {
namespace {

struct Named {
  Box box;
  std::string name;  // e.g. "pillars[3]" or "slot A04"
};

double point_box_distance(const Vec2& p, const Box& b) {
  const double c = std::cos(b.pose.theta), s = std::sin(b.pose.theta);
  const double dx = p.x - b.pose.x, dy = p.y - b.pose.y;
  const double u = std::abs(c * dx + s * dy) - b.length / 2, v = std::abs(-s * dx + c * dy) - b.width / 2;
  return std::hypot(std::max(u, 0.0), std::max(v, 0.0));
}

std::string fmt(double v) {
  std::ostringstream os;
  os.precision(3);
  os << v;
  return os.str();
}

class Checker {
 public:
  explicit Checker(const Layout& L) : L_(L) {
    const auto obs = L.static_obstacles();
    static const char* outer[4] = {"outer wall (south)", "outer wall (north)", "outer wall (west)", "outer wall (east)"};
    for (std::size_t i = 0; i < obs.size(); ++i) {
      std::string n;
      if (i < 4) n = outer[i];
      else if (i < 4 + L.walls.size()) n = "walls[" + std::to_string(i - 4) + "]";
      else if (i < 4 + L.walls.size() + L.pillars.size()) n = "pillars[" + std::to_string(i - 4 - L.walls.size()) + "]";
      else n = "no_go[" + std::to_string(i - 4 - L.walls.size() - L.pillars.size()) + "]";
      static_.push_back({obs[i], n});
    }
    for (const auto& s : L.slots) cars_.push_back({car_box(L.max_car, s.pose), "slot " + s.id});
  }

  void run() {
    ids();
    robot_spec();
    for (std::size_t i = 0; i < L_.slots.size(); ++i) slot(i);
    for (std::size_t i = 0; i < L_.bays.size(); ++i) bay(i);
    for (std::size_t i = 0; i < L_.homes.size(); ++i) home(i);
  }

  std::vector<LayoutIssue> issues;

 private:
  void add(const std::string& field, const std::string& msg) { issues.push_back({field, 0, msg}); }

  // First obstacle (static or a parked max-size car other than `skip_slot`) overlapping b.
  const Named* blocker(const Box& b, int skip_slot = -1) const {
    for (const auto& o : static_)
      if (overlaps(b, o.box)) return &o;
    for (std::size_t k = 0; k < cars_.size(); ++k)
      if (static_cast<int>(k) != skip_slot && overlaps(b, cars_[k].box)) return &cars_[k];
    return nullptr;
  }
  // Nearest obstacle to p (static or cars other than skip_slot) and its distance.
  std::pair<double, const Named*> nearest(const Vec2& p, int skip_slot) const {
    std::pair<double, const Named*> best{1e18, nullptr};
    for (const auto& o : static_) best = std::min(best, {point_box_distance(p, o.box), &o});
    for (std::size_t k = 0; k < cars_.size(); ++k)
      if (static_cast<int>(k) != skip_slot) best = std::min(best, {point_box_distance(p, cars_[k].box), &cars_[k]});
    return best;
  }

  void ids() {
    auto unique = [&](const char* what, const auto& items) {
      std::set<std::string> seen;
      for (std::size_t i = 0; i < items.size(); ++i)
        if (!seen.insert(items[i].id).second)
          add(std::string(what) + "[" + std::to_string(i) + "].id", "duplicate id '" + items[i].id + "'");
    };
    unique("slots", L_.slots);
    unique("bays", L_.bays);
    unique("homes", L_.homes);
    unique("robots", L_.robots);
    unique("pairs", L_.pairs);
    if (L_.slots.empty()) add("slots", "a garage needs at least one slot");
    bool entry = false, exit = false;
    for (const auto& b : L_.bays) {
      entry = entry || b.kind != Bay::Kind::Exit;
      exit = exit || b.kind != Bay::Kind::Entry;
    }
    if (!entry) add("bays", "no entry bay (kind \"entry\" or \"both\")");
    if (!exit) add("bays", "no exit bay (kind \"exit\" or \"both\")");
    std::set<std::string> homes_used;
    for (std::size_t i = 0; i < L_.robots.size(); ++i) {
      const std::string f = "robots[" + std::to_string(i) + "].home";
      if (!L_.find_home(L_.robots[i].home)) add(f, "unknown home '" + L_.robots[i].home + "'");
      else if (!homes_used.insert(L_.robots[i].home).second) add(f, "home '" + L_.robots[i].home + "' is used by two robots");
    }
    if (L_.pairs.empty()) add("pairs", "a garage needs at least one robot pair");
    std::map<std::string, std::string> in_pair;
    for (std::size_t i = 0; i < L_.pairs.size(); ++i) {
      for (int k = 0; k < 2; ++k) {
        const std::string f = "pairs[" + std::to_string(i) + "].robots[" + std::to_string(k) + "]";
        const std::string& r = L_.pairs[i].robots[k];
        bool known = false;
        for (const auto& re : L_.robots) known = known || re.id == r;
        if (!known) add(f, "unknown robot '" + r + "'");
        else if (auto [it, fresh] = in_pair.emplace(r, L_.pairs[i].id); !fresh)
          add(f, "robot '" + r + "' is already in pair '" + it->second + "'");
      }
    }
  }

  void robot_spec() {
    const auto& r = L_.robot;
    if (r.length > L_.max_car.length)
      add("robot.length", "a robot longer than the largest car cannot dock beside it");
    if (r.insertion > r.width) add("robot.insertion", "docking insertion longer than the robot is wide");
  }

  // The strip beside a car where a robot docks and the corridor it drives in by, from the car
  // centre line to `front` (m along the heading), on side `side` (+1 left, -1 right).
  Box gap_box(const Pose2& pose, int side, double front) const {
    const auto& r = L_.robot;
    const double w = r.dock_gap + r.width + r.insertion;
    const double y = side * (L_.max_car.width / 2 + w / 2);
    const double x0 = -r.length / 2, x1 = std::max(front, r.length / 2);
    return {compose(pose, {(x0 + x1) / 2, y, 0}), x1 - x0, w};
  }

  void gaps(const std::string& field, const std::string& what, const Pose2& pose, double front, int self) {
    const double need = L_.robot.dock_gap + L_.robot.width + L_.robot.insertion;
    for (int side : {+1, -1}) {
      const Box g = gap_box(pose, side, front);
      const char* sname = side > 0 ? "left" : "right";
      if (!inside(g, L_.outline_min, L_.outline_max)) {
        add(field, what + ": the robot gap on its " + sname + " side (" + fmt(need) + " m beside the car) leaves the garage outline");
      } else if (const Named* b = blocker(g, self)) {
        add(field, what + ": the robot gap on its " + sname + " side (" + fmt(need) + " m beside the largest car, from its middle to its front) is blocked by " + b->name);
      }
    }
  }

  void turn_room(const std::string& field, const std::string& what, const Vec2& centre, int self) {
    const double need = assembly_radius(L_.robot, L_.max_car);
    auto [d, who] = nearest(centre, self);
    const bool out = centre.x - need < L_.outline_min.x || centre.y - need < L_.outline_min.y ||
                     centre.x + need > L_.outline_max.x || centre.y + need > L_.outline_max.y;
    if (d < need && who) {
      add(field, what + ": not enough room for the carried assembly to turn: it needs a circle of radius " + fmt(need) +
                     " m at (" + fmt(centre.x) + ", " + fmt(centre.y) + "), " + who->name + " is " + fmt(d) + " m away");
    } else if (out) {
      add(field, what + ": not enough room for the carried assembly to turn: a circle of radius " + fmt(need) +
                     " m at (" + fmt(centre.x) + ", " + fmt(centre.y) + ") leaves the garage outline");
    }
  }

  void slot(std::size_t i) {
    const Slot& s = L_.slots[i];
    const std::string f = "slots[" + std::to_string(i) + "]";
    const std::string what = "slot " + s.id;
    const Box sb{s.pose, s.length, s.width};
    if (s.length < L_.max_car.length || s.width < L_.max_car.width) {
      add(f + ".size", what + ": smaller than the largest car (" + fmt(L_.max_car.length) + " x " + fmt(L_.max_car.width) + " m)");
      return;
    }
    if (!inside(sb, L_.outline_min, L_.outline_max)) {
      add(f + ".pose", what + ": outside the garage outline");
      return;
    }
    for (const auto& o : static_)
      if (overlaps(sb, o.box)) add(f + ".pose", what + ": overlaps " + o.name);
    for (std::size_t k = 0; k < i; ++k)
      if (overlaps(sb, Box{L_.slots[k].pose, L_.slots[k].length, L_.slots[k].width}))
        add(f + ".pose", what + ": overlaps slot " + L_.slots[k].id);
    gaps(f + ".pose", what, s.pose, s.length / 2, static_cast<int>(i));
    // Leaving the slot forwards, the assembly must be able to turn in the aisle.
    const double r = assembly_radius(L_.robot, L_.max_car);
    const double out = s.length / 2 + r + 0.05;
    const Named* b = nullptr;
    for (const Box& part : assembly_parts(L_.robot, L_.max_car, s.pose)) {
      // The part swept forwards by `out`.
      const Box sweep{compose(part.pose, {out / 2, 0, 0}), part.length + out, part.width};
      if (!b) b = blocker(sweep, static_cast<int>(i));
    }
    if (b) {
      add(f + ".pose", what + ": the carried assembly cannot leave it forwards: blocked by " + b->name);
    } else {
      const Pose2 c = compose(s.pose, {out, 0, 0});
      turn_room(f + ".pose", what, {c.x, c.y}, static_cast<int>(i));
    }
  }

  void bay(std::size_t i) {
    const Bay& b = L_.bays[i];
    const std::string f = "bays[" + std::to_string(i) + "]";
    const std::string what = "bay " + b.id;
    const Box bb{b.pose, b.length, b.width};
    if (b.length < L_.max_car.length || b.width < L_.max_car.width) {
      add(f + ".size", what + ": smaller than the largest car");
      return;
    }
    if (!inside(bb, L_.outline_min, L_.outline_max)) {
      add(f + ".pose", what + ": outside the garage outline");
      return;
    }
    if (const Named* o = blocker(bb)) add(f + ".pose", what + ": overlaps " + o->name);
    gaps(f + ".pose", what, b.pose, L_.robot.length / 2, -1);
    turn_room(f + ".pose", what, {b.pose.x, b.pose.y}, -1);
  }

  void home(std::size_t i) {
    const Home& h = L_.homes[i];
    const std::string f = "homes[" + std::to_string(i) + "].pose";
    const Box rb = robot_box(L_.robot, h.pose);
    if (!inside(rb, L_.outline_min, L_.outline_max)) {
      add(f, "home " + h.id + ": robot footprint outside the garage outline");
      return;
    }
    if (const Named* o = blocker(rb)) add(f, "home " + h.id + ": robot footprint overlaps " + o->name);
    for (std::size_t k = 0; k < L_.slots.size(); ++k) {
      const auto& s = L_.slots[k];
      for (int side : {+1, -1})
        if (overlaps(rb, gap_box(s.pose, side, s.length / 2)))
          add(f, "home " + h.id + ": robot footprint blocks the robot gap of slot " + s.id);
    }
    for (const auto& b : L_.bays)
      if (overlaps(rb, Box{b.pose, b.length, b.width})) add(f, "home " + h.id + ": robot footprint overlaps bay " + b.id);
    for (std::size_t k = 0; k < i; ++k)
      if (overlaps(rb, robot_box(L_.robot, L_.homes[k].pose)))
        add(f, "home " + h.id + ": robot footprint overlaps home " + L_.homes[k].id);
  }

  const Layout& L_;
  std::vector<Named> static_;
  std::vector<Named> cars_;
};

}  // namespace

std::vector<LayoutIssue> validate_layout(const Layout& layout) {
  Checker c(layout);
  c.run();
  return std::move(c.issues);
}

}  // namespace icart::layout
