#include "world.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fcl/broadphase/broadphase_dynamic_AABB_tree.h>
#include <fcl/geometry/shape/box.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/distance.h>

namespace icart::planner::detail {

using layout::compose;

std::array<Box, 3> Shape::at(const Pose2& q, double margin) const {
  std::array<Box, 3> out{};
  for (int i = 0; i < n; ++i) {
    const Box& p = parts[static_cast<std::size_t>(i)];
    out[static_cast<std::size_t>(i)] = layout::inflated(Box{compose(q, p.pose), p.length, p.width}, margin);
  }
  return out;
}

Obb to_obb(const Box& b) {
  Obb o;
  o.x = b.pose.x;
  o.y = b.pose.y;
  o.c = std::cos(b.pose.theta);
  o.s = std::sin(b.pose.theta);
  o.hl = b.length / 2;
  o.hw = b.width / 2;
  o.ex = std::abs(o.c) * o.hl + std::abs(o.s) * o.hw;
  o.ey = std::abs(o.s) * o.hl + std::abs(o.c) * o.hw;
  return o;
}

bool overlap(const Obb& a, const Obb& b) {
  constexpr double eps = 1e-9;
  const double dx = b.x - a.x, dy = b.y - a.y;
  if (std::abs(dx) >= a.ex + b.ex - eps || std::abs(dy) >= a.ey + b.ey - eps) return false;
  const double uu = a.c * b.c + a.s * b.s, uv = -a.c * b.s + a.s * b.c;
  const double vu = -a.s * b.c + a.c * b.s, vv = a.s * b.s + a.c * b.c;
  if (std::abs(dx * a.c + dy * a.s) >= a.hl + b.hl * std::abs(uu) + b.hw * std::abs(uv) - eps) return false;
  if (std::abs(-dx * a.s + dy * a.c) >= a.hw + b.hl * std::abs(vu) + b.hw * std::abs(vv) - eps) return false;
  if (std::abs(dx * b.c + dy * b.s) >= b.hl + a.hl * std::abs(uu) + a.hw * std::abs(vu) - eps) return false;
  if (std::abs(-dx * b.s + dy * b.c) >= b.hw + a.hl * std::abs(uv) + a.hw * std::abs(vv) - eps) return false;
  return true;
}

std::array<Obb, 3> Shape::obbs(const Pose2& q, double margin) const {
  std::array<Obb, 3> out{};
  const double c = std::cos(q.theta), s = std::sin(q.theta);
  for (int i = 0; i < n; ++i) {
    const Box& p = parts[static_cast<std::size_t>(i)];
    Obb& o = out[static_cast<std::size_t>(i)];
    o.x = q.x + c * p.pose.x - s * p.pose.y;
    o.y = q.y + s * p.pose.x + c * p.pose.y;
    o.c = c;
    o.s = s;
    o.hl = p.length / 2 + margin;
    o.hw = p.width / 2 + margin;
    o.ex = std::abs(c) * o.hl + std::abs(s) * o.hw;
    o.ey = std::abs(s) * o.hl + std::abs(c) * o.hw;
  }
  return out;
}

namespace {
double far_corner(const Box& b) {
  double r = 0;
  for (const auto& c : layout::corners(b)) r = std::max(r, std::hypot(c.x, c.y));
  return r;
}
}  // namespace

Shape Shape::robot(const layout::RobotSpec& r) {
  Shape s;
  s.n = 1;
  s.parts[0] = Box{{0, 0, 0}, r.length, r.width};
  s.radius = far_corner(s.parts[0]);
  return s;
}

Shape Shape::car(const layout::CarSpec& c) {
  Shape s;
  s.n = 1;
  s.parts[0] = Box{{0, 0, 0}, c.length, c.width};
  s.radius = far_corner(s.parts[0]);
  return s;
}

Shape Shape::assembly(const layout::RobotSpec& r, const layout::CarSpec& c) {
  Shape s;
  s.n = 3;
  s.parts = layout::assembly_parts(r, c, {0, 0, 0});
  for (const auto& p : s.parts) s.radius = std::max(s.radius, far_corner(p));
  return s;
}

// ---------------------------------------------------------------- FastWorld

void FastWorld::Grid::init(const layout::Layout& L, double cell_size) {
  cell = cell_size;
  x0 = L.outline_min.x - 2;
  y0 = L.outline_min.y - 2;
  nx = static_cast<int>(std::ceil((L.outline_max.x - L.outline_min.x + 4) / cell)) + 1;
  ny = static_cast<int>(std::ceil((L.outline_max.y - L.outline_min.y + 4) / cell)) + 1;
  cells.assign(static_cast<std::size_t>(nx * ny), {});
}

void FastWorld::Grid::insert(const Obb& b, int id) {
  const int i0 = std::clamp(static_cast<int>(std::floor((b.x - b.ex - x0) / cell)), 0, nx - 1);
  const int i1 = std::clamp(static_cast<int>(std::floor((b.x + b.ex - x0) / cell)), 0, nx - 1);
  const int j0 = std::clamp(static_cast<int>(std::floor((b.y - b.ey - y0) / cell)), 0, ny - 1);
  const int j1 = std::clamp(static_cast<int>(std::floor((b.y + b.ey - y0) / cell)), 0, ny - 1);
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) cells[static_cast<std::size_t>(j * nx + i)].push_back(id);
}

void FastWorld::Grid::remove(int id) {
  for (auto& c : cells) c.erase(std::remove(c.begin(), c.end(), id), c.end());
}

template <class F>
bool FastWorld::Grid::any(const Obb& b, F&& hit) const {
  const int i0 = std::clamp(static_cast<int>(std::floor((b.x - b.ex - x0) / cell)), 0, nx - 1);
  const int i1 = std::clamp(static_cast<int>(std::floor((b.x + b.ex - x0) / cell)), 0, nx - 1);
  const int j0 = std::clamp(static_cast<int>(std::floor((b.y - b.ey - y0) / cell)), 0, ny - 1);
  const int j1 = std::clamp(static_cast<int>(std::floor((b.y + b.ey - y0) / cell)), 0, ny - 1);
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i)
      for (int id : cells[static_cast<std::size_t>(j * nx + i)])
        if (hit(id)) return true;
  return false;
}

FastWorld::FastWorld(const layout::Layout& layout) : L_(layout), static_(layout.static_obstacles()) {
  static_grid_.init(layout, 2.0);
  car_grid_.init(layout, 3.0);
  for (const auto& b : static_) static_obb_.push_back(to_obb(b));
  for (std::size_t i = 0; i < static_.size(); ++i) static_grid_.insert(static_obb_[i], static_cast<int>(i));
  cars_.resize(layout.slots.size());
  car_obb_.resize(layout.slots.size());
  for (const auto& s : layout.slots) max_cars_.push_back(layout::car_box(layout.max_car, s.pose));
  for (const auto& h : layout.homes) homes_.push_back(layout::robot_box(layout.robot, h.pose));
}

void FastWorld::set_car(int slot, std::optional<Box> car) {
  auto& c = cars_.at(static_cast<std::size_t>(slot));
  if (c) car_grid_.remove(slot);
  c = car;
  if (c) {
    car_obb_[static_cast<std::size_t>(slot)] = to_obb(*c);
    car_grid_.insert(car_obb_[static_cast<std::size_t>(slot)], slot);
  }
}

bool FastWorld::static_free(const Obb& b) const {
  constexpr double eps = 1e-9;
  if (b.x - b.ex < L_.outline_min.x - eps || b.y - b.ey < L_.outline_min.y - eps || b.x + b.ex > L_.outline_max.x + eps ||
      b.y + b.ey > L_.outline_max.y + eps)
    return false;
  return !static_grid_.any(b, [&](int id) { return overlap(b, static_obb_[static_cast<std::size_t>(id)]); });
}

bool FastWorld::dynamic_free(const Obb& b, const Context& ctx) const {
  if (car_grid_.any(b, [&](int id) { return id != ctx.exclude_slot && overlap(b, car_obb_[static_cast<std::size_t>(id)]); }))
    return false;
  for (std::size_t i = 0; i < ctx.extra_obb.size(); ++i)
    if (static_cast<int>(i) != ctx.exclude_extra && overlap(b, ctx.extra_obb[i])) return false;
  return true;
}

namespace {
double point_box(const layout::Vec2& p, const Box& b) {
  const double c = std::cos(b.pose.theta), s = std::sin(b.pose.theta);
  const double dx = p.x - b.pose.x, dy = p.y - b.pose.y;
  const double u = std::abs(c * dx + s * dy) - b.length / 2, v = std::abs(-s * dx + c * dy) - b.width / 2;
  if (u <= 0 && v <= 0) return 0.0;
  return std::hypot(std::max(u, 0.0), std::max(v, 0.0));
}
}  // namespace

double FastWorld::clearance_static(const layout::Vec2& p) const {
  double d = std::min({p.x - L_.outline_min.x, p.y - L_.outline_min.y, L_.outline_max.x - p.x, L_.outline_max.y - p.y});
  for (const auto& b : static_) d = std::min(d, point_box(p, b));
  return std::max(d, 0.0);
}

double FastWorld::clearance_slot_cars(const layout::Vec2& p) const {
  double d = std::numeric_limits<double>::infinity();
  for (const auto& b : max_cars_) d = std::min(d, point_box(p, b));
  return d;
}

double FastWorld::clearance_homes(const layout::Vec2& p) const {
  double d = std::numeric_limits<double>::infinity();
  for (const auto& b : homes_) d = std::min(d, point_box(p, b));
  return d;
}

bool FastWorld::disc_free_dynamic(const layout::Vec2& p, double r, const Context& ctx) const {
  constexpr double eps = 1e-6;
  Obb q;
  q.x = p.x;
  q.y = p.y;
  q.hl = q.hw = q.ex = q.ey = r;
  if (car_grid_.any(q, [&](int id) {
        const auto& c = cars_[static_cast<std::size_t>(id)];
        return id != ctx.exclude_slot && c && point_box(p, *c) < r - eps;
      }))
    return false;
  for (std::size_t i = 0; i < ctx.extra.size(); ++i)
    if (static_cast<int>(i) != ctx.exclude_extra && point_box(p, ctx.extra[i]) < r - eps) return false;
  return true;
}

// ---------------------------------------------------------------- FclWorld

namespace {
constexpr double kHeight = 2.0;

fcl::Transform3d tf(const Pose2& p) {
  fcl::Transform3d t = fcl::Transform3d::Identity();
  t.translation() = fcl::Vector3d(p.x, p.y, kHeight / 2);
  t.linear() = Eigen::AngleAxisd(p.theta, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return t;
}

std::unique_ptr<fcl::CollisionObjectd> object(const Box& b) {
  auto geom = std::make_shared<fcl::Boxd>(b.length, b.width, kHeight);
  auto o = std::make_unique<fcl::CollisionObjectd>(geom, tf(b.pose));
  o->computeAABB();  // fcl#40: the AABB is not updated by the constructor's transform otherwise
  return o;
}

struct QueryData {
  intptr_t exclude_tag = 0;
  bool hit = false;
};

bool collide_cb(fcl::CollisionObjectd* a, fcl::CollisionObjectd* b, void* data) {
  auto* q = static_cast<QueryData*>(data);
  const auto ta = reinterpret_cast<intptr_t>(a->getUserData()), tb = reinterpret_cast<intptr_t>(b->getUserData());
  if ((q->exclude_tag != 0 && (ta == q->exclude_tag || tb == q->exclude_tag))) return false;
  fcl::CollisionRequestd req;
  fcl::CollisionResultd res;
  fcl::collide(a, b, req, res);
  if (res.isCollision()) q->hit = true;
  return q->hit;
}
}  // namespace

struct FclWorld::Impl {
  layout::Vec2 min, max;
  // Query objects reused per box size (setTransform + computeAABB per query).
  mutable std::vector<std::pair<std::pair<double, double>, std::unique_ptr<fcl::CollisionObjectd>>> queries;
  fcl::CollisionObjectd* query(const Box& b) const {
    for (auto& [k, o] : queries)
      if (k.first == b.length && k.second == b.width) {
        o->setTransform(tf(b.pose));
        o->computeAABB();  // fcl#40: without it the broadphase uses a stale AABB
        return o.get();
      }
    if (queries.size() > 16) queries.clear();
    queries.emplace_back(std::make_pair(b.length, b.width), object(b));
    return queries.back().second.get();
  }
  std::vector<std::unique_ptr<fcl::CollisionObjectd>> statics;
  std::vector<std::unique_ptr<fcl::CollisionObjectd>> cars;  // per slot, may be null
  fcl::DynamicAABBTreeCollisionManagerd manager;
};

FclWorld::FclWorld(const layout::Layout& layout) : impl_(std::make_unique<Impl>()) {
  impl_->min = layout.outline_min;
  impl_->max = layout.outline_max;
  for (const auto& b : layout.static_obstacles()) {
    impl_->statics.push_back(object(b));
    impl_->statics.back()->setUserData(reinterpret_cast<void*>(intptr_t{-1}));
    impl_->manager.registerObject(impl_->statics.back().get());
  }
  impl_->cars.resize(layout.slots.size());
  impl_->manager.setup();
}

FclWorld::~FclWorld() = default;

void FclWorld::set_car(int slot, std::optional<Box> car) {
  auto& c = impl_->cars.at(static_cast<std::size_t>(slot));
  if (c) impl_->manager.unregisterObject(c.get());
  c.reset();
  if (car) {
    c = object(*car);
    c->setUserData(reinterpret_cast<void*>(intptr_t{slot + 1}));
    impl_->manager.registerObject(c.get());
  }
  impl_->manager.update();
}

bool FclWorld::collides(const Box& b, const Context& ctx) const {
  if (!layout::inside(b, impl_->min, impl_->max)) return true;
  fcl::CollisionObjectd* q = impl_->query(b);
  QueryData data;
  data.exclude_tag = ctx.exclude_slot >= 0 ? ctx.exclude_slot + 1 : 0;
  impl_->manager.collide(q, &data, collide_cb);
  if (data.hit) return true;
  fcl::CollisionRequestd req;
  const auto& qa = q->getAABB();
  for (std::size_t i = 0; i < ctx.extra.size(); ++i) {
    if (static_cast<int>(i) == ctx.exclude_extra) continue;
    if (i < ctx.extra_obb.size()) {  // AABB prefilter
      const Obb& o = ctx.extra_obb[i];
      if (o.x + o.ex < qa.min_[0] || o.x - o.ex > qa.max_[0] || o.y + o.ey < qa.min_[1] || o.y - o.ey > qa.max_[1]) continue;
    }
    auto e = object(ctx.extra[i]);
    fcl::CollisionResultd res;
    fcl::collide(q, e.get(), req, res);
    if (res.isCollision()) return true;
  }
  return false;
}

double fcl_box_distance(const Box& a, const Box& b) {
  auto oa = object(a), ob = object(b);
  fcl::DistanceRequestd req;
  req.gjk_solver_type = fcl::GST_INDEP;  // GST_LIBCCD gives wrong box-box distances (fcl#508)
  fcl::DistanceResultd res;
  fcl::distance(oa.get(), ob.get(), req, res);
  return std::max(0.0, res.min_distance);
}

double FclWorld::distance(const Box& b) const {
  // Brute force over objects: the broadphase distance is unreliable for registered objects (fcl#480).
  double d = std::numeric_limits<double>::infinity();
  auto consider = [&](const fcl::CollisionObjectd& o) {
    const auto* g = static_cast<const fcl::Boxd*>(o.collisionGeometry().get());
    const auto& t = o.getTransform();
    const double th = std::atan2(t.linear()(1, 0), t.linear()(0, 0));
    d = std::min(d, fcl_box_distance(b, Box{{t.translation().x(), t.translation().y(), th}, g->side[0], g->side[1]}));
  };
  for (const auto& o : impl_->statics) consider(*o);
  for (const auto& o : impl_->cars)
    if (o) consider(*o);
  return d;
}

}  // namespace icart::planner::detail
