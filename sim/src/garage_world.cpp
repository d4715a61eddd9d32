#include "icart/sim/garage_world.hpp"

#include <fcl/broadphase/broadphase_dynamic_AABB_tree.h>
#include <fcl/geometry/shape/box.h>
#include <fcl/narrowphase/collision.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <set>
#include <stdexcept>

namespace icart::sim {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kHeight = 2.0;

Vec3 v3(const layout::Pose2& p) { return {p.x, p.y, p.theta}; }
layout::Pose2 p2(const Vec3& v) { return {v.x(), v.y(), v.z()}; }

fcl::Transform3d tf(const Vec3& p) {
  fcl::Transform3d t = fcl::Transform3d::Identity();
  t.translation() = fcl::Vector3d(p.x(), p.y(), kHeight / 2);
  t.linear() = Eigen::AngleAxisd(p.z(), Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return t;
}

struct Object {
  std::string name;
  int kind = 0;  // 0 static, 1 robot, 2 car
  int index = -1;
  std::unique_ptr<fcl::CollisionObjectd> obj;
};

std::array<Eigen::Vector2d, 4> corners(const Vec3& p, double l, double w) {
  const Eigen::Vector2d c(p.x(), p.y()), u(std::cos(p.z()), std::sin(p.z())), v(-u.y(), u.x());
  return {c + 0.5 * l * u + 0.5 * w * v, c - 0.5 * l * u + 0.5 * w * v, c - 0.5 * l * u - 0.5 * w * v,
          c + 0.5 * l * u - 0.5 * w * v};
}

double pointSegment(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double s = std::clamp((p - a).dot(ab) / std::max(ab.squaredNorm(), 1e-300), 0.0, 1.0);
  return (a + s * ab - p).norm();
}

// Separating axis test for two convex quadrilaterals.
bool overlap(const std::array<Eigen::Vector2d, 4>& A, const std::array<Eigen::Vector2d, 4>& B) {
  for (const auto* P : {&A, &B}) {
    for (std::size_t i = 0; i < 4; ++i) {
      const Eigen::Vector2d e = (*P)[(i + 1) % 4] - (*P)[i];
      const Eigen::Vector2d n(-e.y(), e.x());
      double amin = 1e300, amax = -1e300, bmin = 1e300, bmax = -1e300;
      for (const auto& q : A) {
        amin = std::min(amin, n.dot(q));
        amax = std::max(amax, n.dot(q));
      }
      for (const auto& q : B) {
        bmin = std::min(bmin, n.dot(q));
        bmax = std::max(bmax, n.dot(q));
      }
      if (amax < bmin || bmax < amin) return false;
    }
  }
  return true;
}

}  // namespace

AssemblyParams assembly_for_car(const CarriageParams& k, double car_mass_kg, const layout::CarSpec& car,
                                double lifter_offset_m) {
  if (!(car_mass_kg > 0) || !(k.lifter_mass_kg >= 0) || !(k.rolling_coefficient >= 0))
    throw std::invalid_argument("assembly: car mass must be positive, lifter mass and rolling coefficient >= 0");
  AssemblyParams a;
  a.mass = car_mass_kg + 2.0 * k.lifter_mass_kg;
  a.inertia = layout::carried_yaw_inertia(car_mass_kg, car.length, car.width, k.lifter_mass_kg, lifter_offset_m);
  a.friction_force = k.rolling_coefficient * a.mass * kGravity;
  a.friction_torque = a.friction_force * 0.5 * std::hypot(car.wheelbase, car.track);
  a.static_factor = k.static_factor;
  a.stick_speed = k.stick_speed;
  a.stick_rate = k.stick_rate;
  return a;
}

double rectangleDistance(const Vec3& a, double la, double wa, const Vec3& b, double lb, double wb) noexcept {
  const auto A = corners(a, la, wa), B = corners(b, lb, wb);
  if (overlap(A, B)) return 0.0;
  double d = 1e300;
  for (std::size_t i = 0; i < 4; ++i)
    for (std::size_t k = 0; k < 4; ++k) {
      d = std::min(d, pointSegment(A[i], B[k], B[(k + 1) % 4]));
      d = std::min(d, pointSegment(B[i], A[k], A[(k + 1) % 4]));
    }
  return d;
}

struct GarageWorld::Impl {
  GarageWorldOptions opt;
  double t = 0.0;
  std::uint64_t steps = 0;
  std::vector<std::string> robot_ids;
  std::vector<SimBase> bases;
  std::vector<hw::Lift> lift_cmd;
  std::vector<int> engaged;     // car per robot, -1
  std::vector<Vec3> anchor;     // lifter anchor of each robot in its car's frame
  std::vector<Vec3> true_wrench, sensed;
  std::vector<control::CasterState> enc;
  std::vector<CarPlacement> cars;
  std::vector<std::unique_ptr<Assembly>> carried;  // per car, while carried
  std::mt19937_64 rng;
  std::normal_distribution<double> normal{0.0, 1.0};
  std::vector<WorldContact> contacts;
  std::vector<Object> objects;
  fcl::DynamicAABBTreeCollisionManagerd manager;
  std::set<std::pair<int, int>> touching;
  std::vector<char> present;
  std::vector<layout::CarSpec> spec;
  std::vector<int> car_object;  // index in objects
  RobotClearance clearance, carried_clearance;
  // Localisers: each robot's fixes measured and not yet delivered (oldest
  // first), the next measurement instant, and the fix delivered this step.
  static constexpr std::size_t kFixesInFlight = 64;
  std::mt19937_64 fix_rng;
  std::vector<std::array<PoseFix, kFixesInFlight>> fix_queue;  // rings
  std::vector<std::size_t> fix_head, fix_count;
  std::vector<double> next_fix_t;
  std::vector<char> fix_ready;
  std::vector<PoseFix> fix_out;

  void localise(std::size_t i) {
    const PoseFixParams& p = opt.pose_fix;
    fix_ready[i] = 0;
    if (p.rate_hz <= 0.0) return;
    if (t + 1e-12 >= next_fix_t[i]) {
      next_fix_t[i] += 1.0 / p.rate_hz;
      const Vec3& truth = bases[i].pose();
      PoseFix f;
      f.pose = Vec3(truth.x() + p.noise_m * normal(fix_rng), truth.y() + p.noise_m * normal(fix_rng),
                    control::wrapAngle(truth.z() + p.noise_rad * normal(fix_rng)));
      f.measured_t = t;
      fix_queue[i][(fix_head[i] + fix_count[i]) % kFixesInFlight] = f;
      ++fix_count[i];  // the options keep it below kFixesInFlight
    }
    const PoseFix& oldest = fix_queue[i][fix_head[i]];
    if (fix_count[i] > 0 && oldest.measured_t + p.latency_s <= t + 1e-12) {
      fix_out[i] = oldest;
      fix_head[i] = (fix_head[i] + 1) % kFixesInFlight;
      --fix_count[i];
      fix_ready[i] = 1;
    }
  }

  void addObject(std::string name, int kind, int index, double len, double wid, const Vec3& pose) {
    Object ob;
    ob.name = std::move(name);
    ob.kind = kind;
    ob.index = index;
    ob.obj = std::make_unique<fcl::CollisionObjectd>(std::make_shared<fcl::Boxd>(len, wid, kHeight), tf(pose));
    ob.obj->computeAABB();
    ob.obj->setUserData(reinterpret_cast<void*>(static_cast<std::intptr_t>(objects.size())));
    objects.push_back(std::move(ob));
  }

  void addCar(const CarPlacement& c0, bool register_now) {
    CarPlacement c = c0;
    if (c.length <= 0) c.length = opt.layout.max_car.length;
    if (c.width <= 0) c.width = opt.layout.max_car.width;
    if (c.mass_kg <= 0) c.mass_kg = layout::nominal_car_mass_kg(c.length, c.width);
    if (!(c.mass_kg >= layout::kMinCarMassKg && c.mass_kg <= layout::kMaxCarMassKg))
      throw std::invalid_argument("car '" + c.id + "': mass must be 500-3000 kg");
    if (!(c.length > 0 && c.width > 0 && c.length < 20 && c.width < 5) || !c.pose.allFinite())
      throw std::invalid_argument("car '" + c.id + "': bad size or pose");
    for (std::size_t i = 0; i < cars.size(); ++i)
      if (present[i] && cars[i].id == c.id) throw std::invalid_argument("car '" + c.id + "' is already in the garage");
    cars.push_back(c);
    carried.emplace_back();
    present.push_back(1);
    spec.push_back(layout::car_of_size(opt.layout.max_car, c.length, c.width, c.mass_kg));
    car_object.push_back(static_cast<int>(objects.size()));
    addObject("car " + c.id, 2, static_cast<int>(cars.size() - 1), c.length, c.width, c.pose);
    if (register_now) {
      manager.registerObject(objects.back().obj.get());
      manager.update();
    }
  }

  Vec3 carTwist(int c) const { return carried[static_cast<std::size_t>(c)] ? carried[static_cast<std::size_t>(c)]->twist() : Vec3::Zero(); }
  Vec3 carPose(int c) const {
    return carried[static_cast<std::size_t>(c)] ? carried[static_cast<std::size_t>(c)]->pose() : cars[static_cast<std::size_t>(c)].pose;
  }

  AssemblyParams assembly(std::size_t c) const {
    if (opt.carriage.model == CarriageParams::Model::kPaperCart) return AssemblyParams{};
    return assembly_for_car(opt.carriage, spec[c].mass_kg, spec[c], layout::dock_offset(opt.layout.robot, spec[c]));
  }

  // Engages robot i's lifter with a car at one of its docked poses.
  void tryEngage(std::size_t i) {
    const Vec3& bp = bases[i].pose();
    for (std::size_t c = 0; c < cars.size(); ++c) {
      if (!present[c]) continue;
      const Vec3 cp = carPose(static_cast<int>(c));
      for (int side : {1, -1}) {
        const Vec3 dock = v3(layout::docked_pose(opt.layout.robot, spec[c], p2(cp), side));
        const Vec3 d = control::poseDiff(bp, dock);
        if (d.head<2>().norm() <= opt.dock_tolerance_m && std::abs(d.z()) <= opt.dock_tolerance_rad) {
          engaged[i] = static_cast<int>(c);
          anchor[i] = control::compose(control::inverse(cp), dock);
          return;
        }
      }
    }
  }

  void updateCarriage(std::size_t c) {
    int n = 0;
    for (std::size_t i = 0; i < bases.size(); ++i) n += engaged[i] == static_cast<int>(c) ? 1 : 0;
    auto& a = carried[c];
    if (n >= 2 && !a) a = std::make_unique<Assembly>(assembly(c), cars[c].pose);
    if (n < 2 && a) {  // set down: it rests on its tyres where it is
      cars[c].pose = a->pose();
      a.reset();
    }
  }

  void monitor() {
    for (auto& o : objects) {
      if (o.kind == 0 || (o.kind == 2 && !present[static_cast<std::size_t>(o.index)])) continue;
      o.obj->setTransform(tf(o.kind == 1 ? bases[static_cast<std::size_t>(o.index)].pose() : carPose(o.index)));
      o.obj->computeAABB();  // fcl#40
    }
    manager.update();
    std::set<std::pair<int, int>> now;
    struct Data {
      std::set<std::pair<int, int>>* now;
    } data{&now};
    manager.collide(&data, [](fcl::CollisionObjectd* a, fcl::CollisionObjectd* b, void* d) {
      const auto ia = static_cast<int>(reinterpret_cast<std::intptr_t>(a->getUserData()));
      const auto ib = static_cast<int>(reinterpret_cast<std::intptr_t>(b->getUserData()));
      fcl::CollisionRequestd req;
      fcl::CollisionResultd res;
      fcl::collide(a, b, req, res);
      if (res.isCollision()) static_cast<Data*>(d)->now->insert({std::min(ia, ib), std::max(ia, ib)});
      return false;
    });
    for (const auto& p : now) {
      const Object& a = objects[static_cast<std::size_t>(p.first)];
      const Object& b = objects[static_cast<std::size_t>(p.second)];
      if (a.kind == 0 && b.kind == 0) continue;  // the building itself
      if (!touching.count(p)) contacts.push_back({t, a.name, b.name});
    }
    touching = std::move(now);
    const double rl = opt.layout.robot.length, rw = opt.layout.robot.width;
    for (std::size_t i = 0; i < bases.size(); ++i)
      for (std::size_t k = i + 1; k < bases.size(); ++k) {
        const double d = rectangleDistance(bases[i].pose(), rl, rw, bases[k].pose(), rl, rw);
        if (clearance.m < 0 || d < clearance.m) clearance = {d, t, robot_ids[i], robot_ids[k]};
      }
    for (std::size_t i = 0; i < bases.size(); ++i) {
      const int c = engaged[i];
      if (c < 0 || !carried[static_cast<std::size_t>(c)]) continue;
      const auto& sp = spec[static_cast<std::size_t>(c)];
      const double d = rectangleDistance(bases[i].pose(), rl, rw, carPose(c), sp.length, sp.width);
      if (carried_clearance.m < 0 || d < carried_clearance.m)
        carried_clearance = {d, t, robot_ids[i], cars[static_cast<std::size_t>(c)].id};
    }
  }
};

GarageWorld::GarageWorld(const GarageWorldOptions& o) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.opt = o;
  m.rng.seed(o.seed);
  if (o.substeps < 1 || o.monitor_every < 1) throw std::invalid_argument("substeps and monitor_every must be >= 1");
  for (const auto& r : o.layout.robots) {
    m.robot_ids.push_back(r.id);
    m.bases.emplace_back(o.geometry, o.limits, v3(o.layout.home_of(r.id)), kPi / 2);
  }
  const std::size_t n = m.bases.size();
  m.lift_cmd.assign(n, hw::Lift::kDown);
  m.engaged.assign(n, -1);
  m.anchor.assign(n, Vec3::Zero());
  m.true_wrench.assign(n, Vec3::Zero());
  m.sensed.assign(n, Vec3::Zero());
  m.enc.resize(n);
  for (std::size_t i = 0; i < n; ++i) m.enc[i] = m.bases[i].casters();
  if (o.pose_fix.rate_hz < 0 || o.pose_fix.noise_m < 0 || o.pose_fix.noise_rad < 0 || o.pose_fix.latency_s < 0)
    throw std::invalid_argument("pose fix rate, noise and latency must be >= 0");
  if (o.pose_fix.latency_s * o.pose_fix.rate_hz + 2.0 > static_cast<double>(Impl::kFixesInFlight))
    throw std::invalid_argument("pose fix latency too long for its rate (at most " +
                                std::to_string(Impl::kFixesInFlight - 2) + " fixes in flight)");
  // A stream of its own: fixes on or off leave every other noise as it was.
  m.fix_rng.seed(o.seed ^ 0x6c6f63616c697365ull);
  m.fix_queue.resize(n);
  m.fix_head.assign(n, 0);
  m.fix_count.assign(n, 0);
  m.fix_ready.assign(n, 0);
  m.fix_out.resize(n);
  m.next_fix_t.resize(n);
  for (std::size_t i = 0; i < n; ++i)
    m.next_fix_t[i] = o.pose_fix.rate_hz > 0 ? (static_cast<double>(i) + 1.0) / (static_cast<double>(n) * o.pose_fix.rate_hz) : 0.0;
  // The collision world: outer walls, interior walls, pillars, robots, cars.
  auto add = [&](std::string name, int kind, int index, double len, double wid, const Vec3& pose) {
    m.addObject(std::move(name), kind, index, len, wid, pose);
  };
  const auto& L = o.layout;
  const double w = L.wall_thickness, cx = 0.5 * (L.outline_min.x + L.outline_max.x), cy = 0.5 * (L.outline_min.y + L.outline_max.y);
  const double lx = L.outline_max.x - L.outline_min.x + 2 * w, ly = L.outline_max.y - L.outline_min.y;
  add("wall south", 0, -1, lx, w, Vec3(cx, L.outline_min.y - w / 2, 0));
  add("wall north", 0, -1, lx, w, Vec3(cx, L.outline_max.y + w / 2, 0));
  add("wall west", 0, -1, w, ly, Vec3(L.outline_min.x - w / 2, cy, 0));
  add("wall east", 0, -1, w, ly, Vec3(L.outline_max.x + w / 2, cy, 0));
  for (std::size_t i = 0; i < L.walls.size(); ++i)
    add("wall " + std::to_string(i), 0, -1, L.walls[i].length, L.walls[i].width, v3(L.walls[i].pose));
  for (std::size_t i = 0; i < L.pillars.size(); ++i)
    add("pillar " + std::to_string(i), 0, -1, L.pillars[i].length, L.pillars[i].width, v3(L.pillars[i].pose));
  for (std::size_t i = 0; i < n; ++i)
    add("robot " + m.robot_ids[i], 1, static_cast<int>(i), L.robot.length, L.robot.width, m.bases[i].pose());
  for (const auto& c : o.cars) m.addCar(c, false);
  for (auto& ob : m.objects) m.manager.registerObject(ob.obj.get());
  m.manager.setup();
  m.monitor();  // contacts present at start are recorded too
}

GarageWorld::~GarageWorld() = default;

int GarageWorld::robotCount() const noexcept { return static_cast<int>(impl_->bases.size()); }
int GarageWorld::robotIndex(const std::string& id) const noexcept {
  const auto it = std::find(impl_->robot_ids.begin(), impl_->robot_ids.end(), id);
  return it == impl_->robot_ids.end() ? -1 : static_cast<int>(it - impl_->robot_ids.begin());
}
const std::string& GarageWorld::robotId(int i) const { return impl_->robot_ids.at(static_cast<std::size_t>(i)); }
int GarageWorld::carCount() const noexcept { return static_cast<int>(impl_->cars.size()); }
const std::string& GarageWorld::carId(int c) const { return impl_->cars.at(static_cast<std::size_t>(c)).id; }

void GarageWorld::command(int robot, const control::CasterState& target, hw::Lift lift) noexcept {
  const auto i = static_cast<std::size_t>(robot);
  if (i >= impl_->bases.size()) return;
  impl_->bases[i].command(target);
  if (lift != hw::Lift::kKeep) impl_->lift_cmd[i] = lift;
}

void GarageWorld::addCar(const CarPlacement& car) { impl_->addCar(car, true); }

void GarageWorld::removeCar(const std::string& id) {
  Impl& m = *impl_;
  for (std::size_t c = 0; c < m.cars.size(); ++c) {
    if (!m.present[c] || m.cars[c].id != id) continue;
    for (int e : m.engaged)
      if (e == static_cast<int>(c)) throw std::invalid_argument("car '" + id + "' is held by a lifter");
    m.present[c] = 0;
    m.manager.unregisterObject(m.objects[static_cast<std::size_t>(m.car_object[c])].obj.get());
    m.manager.update();
    return;
  }
  throw std::invalid_argument("no car '" + id + "' in the garage");
}

bool GarageWorld::carPresent(int c) const noexcept { return impl_->present[static_cast<std::size_t>(c)] != 0; }

void GarageWorld::setRobotPose(int robot, const Vec3& pose) {
  impl_->bases.at(static_cast<std::size_t>(robot)).setPose(pose);
}

void GarageWorld::halt(int robot) noexcept {
  const auto i = static_cast<std::size_t>(robot);
  if (i < impl_->bases.size()) impl_->bases[i].stop();
}

void GarageWorld::step(double dt) {
  Impl& m = *impl_;
  const std::size_t n = m.bases.size();
  // Lifters.
  for (std::size_t i = 0; i < n; ++i) {
    const int before = m.engaged[i];
    if (m.lift_cmd[i] == hw::Lift::kUp && m.engaged[i] < 0) m.tryEngage(i);
    if (m.lift_cmd[i] == hw::Lift::kDown) m.engaged[i] = -1;
    if (before != m.engaged[i]) {
      if (before >= 0) m.updateCarriage(static_cast<std::size_t>(before));
      if (m.engaged[i] >= 0) m.updateCarriage(static_cast<std::size_t>(m.engaged[i]));
    }
  }
  const double h = dt / m.opt.substeps;
  std::vector<Vec3> on_car(m.cars.size(), Vec3::Zero());
  for (int k = 0; k < m.opt.substeps; ++k) {
    std::fill(on_car.begin(), on_car.end(), Vec3::Zero());
    for (std::size_t i = 0; i < n; ++i) {
      const int c = m.engaged[i];
      if (c < 0) continue;
      const CouplingWrench cw = couplingWrench(m.opt.coupling, m.anchor[i], m.bases[i].pose(), m.bases[i].worldTwist(),
                                               m.carPose(c), m.carTwist(c));
      on_car[static_cast<std::size_t>(c)] += cw.on_assembly_world;
    }
    for (std::size_t c = 0; c < m.cars.size(); ++c)
      if (m.carried[c]) m.carried[c]->step(h, on_car[c]);
    for (auto& b : m.bases) b.step(h);
  }
  m.t += dt;
  ++m.steps;
  // Sensors.
  for (std::size_t i = 0; i < n; ++i) {
    const int c = m.engaged[i];
    m.true_wrench[i] = c < 0 ? Vec3::Zero()
                             : couplingWrench(m.opt.coupling, m.anchor[i], m.bases[i].pose(), m.bases[i].worldTwist(),
                                              m.carPose(c), m.carTwist(c))
                                   .on_robot_body;
    Vec3 w = m.true_wrench[i];
    if (m.opt.force_noise > 0) {
      w.x() += m.opt.force_noise * m.normal(m.rng);
      w.y() += m.opt.force_noise * m.normal(m.rng);
    }
    if (m.opt.moment_noise > 0) w.z() += m.opt.moment_noise * m.normal(m.rng);
    m.sensed[i] = w;
    control::CasterState e = m.bases[i].casters();
    if (i < m.opt.odometry.size()) {
      const OdometryNoise& on = m.opt.odometry[i];
      for (std::size_t j = 0; j < 2; ++j) {
        if (on.steer > 0) e.steer[j] += on.steer * m.normal(m.rng);
        double scale = 1.0 + on.wheel_bias;
        if (on.wheel_rate > 0) scale += on.wheel_rate * m.normal(m.rng);
        e.wheel_rate[j] *= scale;
      }
    }
    m.enc[i] = e;
    m.localise(i);
  }
  if (m.steps % static_cast<std::uint64_t>(m.opt.monitor_every) == 0) m.monitor();
}

double GarageWorld::time() const noexcept { return impl_->t; }
const Vec3& GarageWorld::basePose(int r) const noexcept { return impl_->bases[static_cast<std::size_t>(r)].pose(); }
const control::CasterState& GarageWorld::encoders(int r) const noexcept { return impl_->enc[static_cast<std::size_t>(r)]; }
const Vec3& GarageWorld::sensorWrench(int r) const noexcept { return impl_->sensed[static_cast<std::size_t>(r)]; }
bool GarageWorld::poseFix(int r, PoseFix& out) const noexcept {
  const auto i = static_cast<std::size_t>(r);
  if (!impl_->fix_ready[i]) return false;
  out = impl_->fix_out[i];
  return true;
}
bool GarageWorld::lifted(int r) const noexcept { return impl_->engaged[static_cast<std::size_t>(r)] >= 0; }
int GarageWorld::liftedCar(int r) const noexcept { return impl_->engaged[static_cast<std::size_t>(r)]; }
Vec3 GarageWorld::carPose(int c) const noexcept { return impl_->carPose(c); }
bool GarageWorld::carCarried(int c) const noexcept { return impl_->carried[static_cast<std::size_t>(c)] != nullptr; }
double GarageWorld::carMass(int c) const noexcept { return impl_->spec[static_cast<std::size_t>(c)].mass_kg; }
AssemblyParams GarageWorld::carAssembly(int c) const { return impl_->assembly(static_cast<std::size_t>(c)); }
const std::vector<WorldContact>& GarageWorld::contacts() const noexcept { return impl_->contacts; }
const RobotClearance& GarageWorld::minRobotClearance() const noexcept { return impl_->clearance; }
const RobotClearance& GarageWorld::minCarriedClearance() const noexcept { return impl_->carried_clearance; }

CarPlacement parseCarPlacement(const std::string& text, const layout::Layout& L) {
  const auto at = text.find('@');
  if (at == std::string::npos || at == 0 || at + 1 == text.size())
    throw std::invalid_argument("car placement '" + text + "': expected ID@SLOT, ID@BAY or ID@x,y,heading_deg (optionally :LxW or :LxW:MASS)");
  CarPlacement c;
  c.id = text.substr(0, at);
  std::string where = text.substr(at + 1);
  if (const auto colon = where.find(':'); colon != std::string::npos) {  // ID@WHERE:LxW[:MASS]
    char tail = 0;
    const std::string spec = where.substr(colon + 1);
    const bool with_mass = spec.find(':') != std::string::npos;
    const int n = with_mass ? std::sscanf(spec.c_str(), "%lfx%lf:%lf%c", &c.length, &c.width, &c.mass_kg, &tail)
                            : std::sscanf(spec.c_str(), "%lfx%lf%c", &c.length, &c.width, &tail);
    if (n != (with_mass ? 3 : 2))
      throw std::invalid_argument("car placement '" + text + "': size must be LENGTHxWIDTH in metres, optionally :MASS in kg");
    where = where.substr(0, colon);
  }
  if (const auto* s = L.find_slot(where)) c.pose = v3(s->pose);
  else if (const auto* b = L.find_bay(where)) c.pose = v3(b->pose);
  else {
    double x = 0, y = 0, h = 0;
    char tail = 0;
    if (std::sscanf(where.c_str(), "%lf,%lf,%lf%c", &x, &y, &h, &tail) != 3)
      throw std::invalid_argument("car placement '" + text + "': no slot or bay '" + where + "' and not x,y,heading_deg");
    c.pose = Vec3(x, y, h * kPi / 180.0);
  }
  return c;
}

}  // namespace icart::sim
