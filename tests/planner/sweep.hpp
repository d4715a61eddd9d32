#pragma once
// An independent dense FCL sweep for the tests: its own FCL boxes, no margin, no code
// shared with the planner's collision worlds.
#include <fcl/geometry/shape/box.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/distance.h>

#include <memory>
#include <string>
#include <vector>

#include "icart/layout/layout.hpp"
#include "icart/layout/trajectory.hpp"

namespace sweep {

inline std::shared_ptr<fcl::CollisionObjectd> box(const icart::layout::Box& b) {
  auto g = std::make_shared<fcl::Boxd>(b.length, b.width, 1.0);
  fcl::Transform3d t = fcl::Transform3d::Identity();
  t.translation() = fcl::Vector3d(b.pose.x, b.pose.y, 0.5);
  t.linear() = Eigen::AngleAxisd(b.pose.theta, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  auto o = std::make_shared<fcl::CollisionObjectd>(g, t);
  o->computeAABB();
  return o;
}

struct World {
  icart::layout::Vec2 min, max;
  std::vector<std::shared_ptr<fcl::CollisionObjectd>> obstacles;
  void add(const icart::layout::Box& b) { obstacles.push_back(box(b)); }
  bool collides(const icart::layout::Box& b) const {
    if (!icart::layout::inside(b, min, max)) return true;
    auto q = box(b);
    fcl::CollisionRequestd req;
    for (const auto& o : obstacles) {
      fcl::CollisionResultd res;
      fcl::collide(q.get(), o.get(), req, res);
      if (res.isCollision()) return true;
    }
    return false;
  }
};

inline World static_world(const icart::layout::Layout& L) {
  World w{L.outline_min, L.outline_max, {}};
  for (const auto& b : L.static_obstacles()) w.add(b);
  return w;
}

/// First time at which the footprint (body-frame boxes) following tr collides; -1 if never.
/// Samples every `dt` seconds (1 cm of travel at 1 m/s).
inline double first_collision(const World& w, const icart::layout::Trajectory& tr,
                              const std::vector<icart::layout::Box>& footprint, double dt = 0.01) {
  for (double t = tr.start_time(); t <= tr.end_time() + 1e-9; t += dt) {
    const auto s = icart::layout::sample(tr, t);
    for (const auto& b : footprint)
      if (w.collides({icart::layout::compose(s.pose, b.pose), b.length, b.width})) return t;
  }
  return -1;
}

}  // namespace sweep
