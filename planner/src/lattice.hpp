#pragma once
// The roadmap (internal): an SE(2) state lattice over the garage for one footprint,
// searched with A*. Static-obstacle validity of states and edges is computed lazily and
// cached for the planner's lifetime; parked cars and per-query extras are checked per query.
#include <chrono>
#include <cstdint>
#include <optional>
#include <vector>

#include "world.hpp"

namespace icart::planner::detail {

struct SearchStats {
  std::uint64_t checks = 0;
  std::uint64_t expansions = 0;
  bool exhausted = false;  ///< the whole reachable lattice was searched without success
  bool timed_out = false;
  std::uint64_t max_expansions = ~std::uint64_t{0};  ///< input: give up (not exhausted) beyond this
};

class Lattice {
 public:
  /// `shape` must contain every footprint later planned with it.
  Lattice(const FastWorld& world, Shape shape, double resolution, int headings, double margin, double weight = 1.05);

  /// One end of a search: a lattice state and the cost of reaching it from the exact pose.
  struct Seed {
    int state = -1;
    double cost = 0;
  };

  int states() const { return nx_ * ny_ * K_; }
  Pose2 pose(int state) const;
  /// Lattice states near `q` (surrounding cells, nearest headings).
  std::vector<int> near(const Pose2& q) const;
  /// State valid against static obstacles and the context.
  bool state_free(int s, const Context& ctx, std::uint64_t& checks);

  /// Distance-to-seeds map over cells: the A* heuristic for searches towards these seeds.
  /// First the 2D shortest distance (m) for the footprint's inscribed disc with a largest
  /// car in every slot; then the cells that leaves out but where the disc is clear of the
  /// static obstacles (free slots, the far side of a slot's car) get the distance from the
  /// nearest valued cell through them plus that cell's value, so that entering a free slot
  /// never lowers the estimate (a search must not flood free slots). +inf only where the
  /// disc meets a static obstacle, i.e. where no state of the footprint is valid.
  std::vector<float> distance_map(const std::vector<Seed>& seeds) const;
  /// The same over cells where the footprint's circumscribed disc fits (any heading is
  /// clear of static obstacles and of a largest car in every slot): paths descending it
  /// can turn anywhere.
  std::vector<float> roomy_map(const std::vector<Seed>& seeds) const;
  /// State's cell has room for the circumscribed disc.
  bool roomy(int state) const {
    return roomy_clearance_[static_cast<std::size_t>(cell_of(state))] >= static_cast<float>(shape_.radius + margin_);
  }

  /// A* from `from` to any of `to`, guided by `h` (a distance_map of `to`). Returns the
  /// state sequence (first in `from`, last in `to`).
  std::optional<std::vector<int>> search(const std::vector<Seed>& from, const std::vector<Seed>& to,
                                         const std::vector<float>& h, const Context& ctx,
                                         std::chrono::steady_clock::time_point deadline, SearchStats& stats);

  /// True when the footprint's inscribed disc (grown by the margin) provably cannot move
  /// between a cell of `a` and a cell of `b`: the 8-connected flood of the cells where the
  /// disc is clear of static obstacles, parked cars and the context, from either side, ends
  /// within `budget` cells without meeting the other. Every valid lattice state has its disc
  /// clear, so then search() would exhaust the lattice; this finds out at a fraction of the
  /// cost (a robot walled into a home pocket by its partner). False when unsure.
  bool disc_separated(const std::vector<Seed>& a, const std::vector<Seed>& b, const Context& ctx, std::size_t budget);

  /// Steepest descent on a distance_map from `state`'s cell to a seed cell: the 2D shortest
  /// path for the footprint's inscribed disc, as cell centres (x, y); empty if stuck.
  std::vector<layout::Vec2> descend(int state, const std::vector<float>& h) const;
  /// Cell index of a state, and the map value there.
  float h_at(int state, const std::vector<float>& h) const { return h[static_cast<std::size_t>(cell_of(state))]; }

  double resolution() const { return res_; }
  int headings() const { return K_; }
  const Shape& shape() const { return shape_; }

 private:
  int cell_of(int s) const { return s / K_; }
  std::vector<float> dijkstra(const std::vector<Seed>& seeds, float need, const std::vector<float>& clearance) const;
  /// Relaxes `d` from all its finite cells into its +inf cells where clearance >= need.
  void extend(std::vector<float>& d, float need, const std::vector<float>& clearance) const;
  bool edge_free(int s, int move, const Context& ctx, std::uint64_t& checks);
  bool check_move(int s, int move, bool dynamic, const Context& ctx, std::uint64_t& checks) const;
  double heading(int k) const;

  const FastWorld& world_;
  Shape shape_;
  double res_;
  int K_;
  double margin_;
  double weight_;
  double x0_, y0_;
  int nx_, ny_;
  double inscribed_;
  std::vector<std::uint32_t> cache_;  // per state: 2 bits per check (known, free)
  std::vector<float> static_clearance_;  // per cell, static obstacles and outline only
  std::vector<float> clearance_;      // per cell, static + every slot's largest car
  std::vector<float> roomy_clearance_;  // the same + a robot on every home
  // A* scratch, reused across queries (generation stamps avoid clearing).
  std::vector<double> g_;
  std::vector<int> parent_;
  std::vector<std::uint32_t> stamp_, closed_, target_;
  std::vector<double> target_cost_;
  std::uint32_t gen_ = 0;
  // Flood scratch per cell (generation stamps): 1 = reached, 2 = a cell of the other side.
  std::vector<std::uint32_t> flood_stamp_;
  std::vector<std::uint8_t> flood_mark_;
  std::uint32_t flood_gen_ = 0;
};

}  // namespace icart::planner::detail
