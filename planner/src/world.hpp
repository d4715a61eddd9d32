#pragma once
// Collision worlds (internal): a fast 2D oriented-box world on a uniform grid, used
// inside the search, and the FCL world kept as the reference for final validation.
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "icart/layout/layout.hpp"

namespace icart::planner::detail {

using layout::Box;
using layout::Pose2;

/// An oriented box with its heading's cosine and sine and its AABB half-extents
/// precomputed, so that overlap tests need no trigonometry.
struct Obb {
  double x = 0, y = 0, c = 1, s = 0, hl = 0, hw = 0, ex = 0, ey = 0;
};
Obb to_obb(const Box& b);
/// Same answers as layout::overlaps (touching is not overlapping).
bool overlap(const Obb& a, const Obb& b);

/// A rigid footprint: up to three boxes given in the body frame (box.pose relative to the
/// body pose). One box for a robot or a car, three for the carried assembly.
struct Shape {
  int n = 0;
  std::array<Box, 3> parts{};
  double radius = 0;  ///< farthest footprint point from the body origin
  /// Parts placed at `q`, grown by `margin`.
  std::array<Box, 3> at(const Pose2& q, double margin) const;
  /// The same as fast boxes (one sincos for all parts; parts share the body heading).
  std::array<Obb, 3> obbs(const Pose2& q, double margin) const;
  static Shape robot(const layout::RobotSpec& r);
  static Shape car(const layout::CarSpec& c);
  static Shape assembly(const layout::RobotSpec& r, const layout::CarSpec& c);
};

/// What a query must avoid beyond the static garage: parked cars (minus `exclude_slot`) and
/// a few extra boxes (cars at bays, standing robots, blocked reservations).
struct Context {
  int exclude_slot = -1;
  std::vector<Box> extra;
  std::vector<Obb> extra_obb;  ///< the same boxes, for the fast world
  int exclude_extra = -1;  ///< index into extra not to collide with (the car being docked to)
  std::string kept_out;  ///< ids of the bays among the extras (for messages), comma-separated
  void add(const Box& b) {
    extra.push_back(b);
    extra_obb.push_back(to_obb(b));
  }
};

class FastWorld {
 public:
  FastWorld(const layout::Layout& layout);
  /// Parked car in slot `slot` (index into layout.slots), or none.
  void set_car(int slot, std::optional<Box> car);
  const std::optional<Box>& car(int slot) const { return cars_[static_cast<std::size_t>(slot)]; }
  /// Box free of the outline, walls, pillars and no-go zones.
  bool static_free(const Obb& b) const;
  /// Box free of parked cars and the context's extras.
  bool dynamic_free(const Obb& b, const Context& ctx) const;
  bool free(const Obb& b, const Context& ctx) const { return static_free(b) && dynamic_free(b, ctx); }
  /// Distance from p to the outline or the nearest static obstacle (for heuristics).
  double clearance_static(const layout::Vec2& p) const;
  /// Distance from p to the nearest slot's largest car (+inf without slots).
  double clearance_slot_cars(const layout::Vec2& p) const;
  /// Distance from p to the nearest robot standing on a home spot (+inf without homes).
  double clearance_homes(const layout::Vec2& p) const;
  /// Disc of radius r at p clear of the parked cars and the context's extras (touching is clear).
  bool disc_free_dynamic(const layout::Vec2& p, double r, const Context& ctx) const;
  const layout::Layout& layout() const { return L_; }

 private:
  struct Grid {
    double x0 = 0, y0 = 0, cell = 2.0;
    int nx = 0, ny = 0;
    std::vector<std::vector<int>> cells;
    void init(const layout::Layout& L, double cell_size);
    void insert(const Obb& b, int id);
    void remove(int id);
    template <class F>
    bool any(const Obb& b, F&& hit) const;
  };
  const layout::Layout& L_;
  std::vector<Box> static_;
  std::vector<Obb> static_obb_;
  Grid static_grid_, car_grid_;
  std::vector<std::optional<Box>> cars_;
  std::vector<Obb> car_obb_;
  std::vector<Box> max_cars_;
  std::vector<Box> homes_;
};

/// The FCL reference world: static obstacles and parked cars as FCL boxes (2 m tall) in a
/// dynamic AABB tree. Distances use the GST_INDEP solver (GST_LIBCCD box-box distance is
/// wrong in FCL 0.7.0, fcl#508).
class FclWorld {
 public:
  explicit FclWorld(const layout::Layout& layout);
  ~FclWorld();
  FclWorld(const FclWorld&) = delete;
  FclWorld& operator=(const FclWorld&) = delete;
  void set_car(int slot, std::optional<Box> car);
  /// True when `b` overlaps an obstacle, a parked car (except ctx.exclude_slot) or an extra.
  bool collides(const Box& b, const Context& ctx) const;
  /// Smallest distance from `b` to a static obstacle or parked car (0 when in contact).
  double distance(const Box& b) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Box-box distance with FCL (GST_INDEP); exposed for the regression test on fcl#508.
double fcl_box_distance(const Box& a, const Box& b);

}  // namespace icart::planner::detail
