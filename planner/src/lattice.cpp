#include "lattice.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <queue>

namespace icart::planner::detail {

namespace {
constexpr int kDx[8] = {1, 1, 0, -1, -1, -1, 0, 1};
constexpr int kDy[8] = {0, 1, 1, 1, 0, -1, -1, -1};
constexpr double kRotWeight = 0.5;  // m of cost per rad of turning in place
constexpr float kInf = std::numeric_limits<float>::infinity();
// Cache bit pairs: 0 state, 1..8 translations, 9 rotation to k+1.
inline bool known(std::uint32_t c, int i) { return (c >> (2 * i)) & 1u; }
inline bool freebit(std::uint32_t c, int i) { return (c >> (2 * i + 1)) & 1u; }

// Calls f(m, neighbour) for each of cell c's 8 neighbours (move m, kDx/kDy) on an nx x ny grid.
template <class F>
void for_each_neighbour(int c, int nx, int ny, F&& f) {
  const int i = c % nx, j = c / nx;
  for (int m = 0; m < 8; ++m) {
    const int ii = i + kDx[m], jj = j + kDy[m];
    if (ii < 0 || jj < 0 || ii >= nx || jj >= ny) continue;
    f(m, jj * nx + ii);
  }
}

using Queue = std::priority_queue<std::pair<float, int>, std::vector<std::pair<float, int>>, std::greater<>>;

// Dijkstra over the grid's cells (8-connected, steps res and res * sqrt 2) from the cells
// queued in q with their values in d, entering only cells where enter(cell) holds.
template <class Enter>
void grid_dijkstra(int nx, int ny, double res, std::vector<float>& d, Queue& q, Enter&& enter) {
  while (!q.empty()) {
    const auto [dc, c] = q.top();
    q.pop();
    if (dc > d[static_cast<std::size_t>(c)]) continue;
    for_each_neighbour(c, nx, ny, [&](int m, int cc) {
      if (!enter(static_cast<std::size_t>(cc))) return;
      const float nd = dc + static_cast<float>(res * ((m & 1) ? std::numbers::sqrt2 : 1.0));
      if (nd < d[static_cast<std::size_t>(cc)]) {
        d[static_cast<std::size_t>(cc)] = nd;
        q.push({nd, cc});
      }
    });
  }
}
}  // namespace

Lattice::Lattice(const FastWorld& world, Shape shape, double resolution, int headings, double margin, double weight)
    : world_(world), shape_(shape), res_(resolution), K_(headings), margin_(margin), weight_(weight) {
  const auto& L = world.layout();
  x0_ = L.outline_min.x + res_ / 2;
  y0_ = L.outline_min.y + res_ / 2;
  nx_ = static_cast<int>(std::floor((L.outline_max.x - L.outline_min.x) / res_));
  ny_ = static_cast<int>(std::floor((L.outline_max.y - L.outline_min.y) / res_));
  inscribed_ = 1e9;
  for (int i = 0; i < shape_.n; ++i) {
    const Box& p = shape_.parts[static_cast<std::size_t>(i)];
    if (std::abs(p.pose.x) < 1e-9 && std::abs(p.pose.y) < 1e-9) inscribed_ = std::min(inscribed_, std::min(p.length, p.width) / 2);
  }
  if (inscribed_ > 1e8) inscribed_ = 0;
  const std::size_t N = static_cast<std::size_t>(states());
  cache_.assign(N, 0);
  g_.assign(N, 0);
  parent_.assign(N, -1);
  stamp_.assign(N, 0);
  closed_.assign(N, 0);
  target_.assign(N, 0);
  target_cost_.assign(N, 0);
  static_clearance_.resize(static_cast<std::size_t>(nx_ * ny_));
  flood_stamp_.assign(static_cast<std::size_t>(nx_ * ny_), 0);
  flood_mark_.assign(static_cast<std::size_t>(nx_ * ny_), 0);
  clearance_.resize(static_cast<std::size_t>(nx_ * ny_));
  roomy_clearance_.resize(static_cast<std::size_t>(nx_ * ny_));
  for (int j = 0; j < ny_; ++j)
    for (int i = 0; i < nx_; ++i) {
      const layout::Vec2 p{x0_ + i * res_, y0_ + j * res_};
      const auto k = static_cast<std::size_t>(j * nx_ + i);
      const double st = world.clearance_static(p);
      const double cl = std::min(st, world.clearance_slot_cars(p));
      static_clearance_[k] = static_cast<float>(st);
      clearance_[k] = static_cast<float>(cl);
      roomy_clearance_[k] = static_cast<float>(std::min(cl, world.clearance_homes(p)));
    }
}

double Lattice::heading(int k) const { return layout::wrap_angle(2 * std::numbers::pi * k / K_); }

Pose2 Lattice::pose(int s) const {
  const int k = s % K_, c = s / K_;
  return {x0_ + (c % nx_) * res_, y0_ + (c / nx_) * res_, heading(k)};
}

std::vector<int> Lattice::near(const Pose2& q) const {
  std::vector<int> out;
  const double fx = (q.x - x0_) / res_, fy = (q.y - y0_) / res_;
  const int i0 = static_cast<int>(std::floor(fx)), j0 = static_cast<int>(std::floor(fy));
  const double fk = layout::wrap_angle(q.theta) / (2 * std::numbers::pi) * K_;
  const int k0 = static_cast<int>(std::floor(fk));
  std::vector<int> ks{((k0 % K_) + K_) % K_, (((k0 + 1) % K_) + K_) % K_};
  if (std::abs(fk - std::round(fk)) < 1e-6) ks = {((static_cast<int>(std::round(fk)) % K_) + K_) % K_};
  for (int dj = 0; dj <= 1; ++dj)
    for (int di = 0; di <= 1; ++di) {
      const int i = i0 + di, j = j0 + dj;
      if (i < 0 || j < 0 || i >= nx_ || j >= ny_) continue;
      for (int k : ks) out.push_back((j * nx_ + i) * K_ + k);
    }
  return out;
}

bool Lattice::state_free(int s, const Context& ctx, std::uint64_t& checks) {
  std::uint32_t& c = cache_[static_cast<std::size_t>(s)];
  const auto boxes = shape_.obbs(pose(s), margin_);
  if (!known(c, 0)) {
    bool ok = true;
    for (int i = 0; i < shape_.n && ok; ++i) ok = world_.static_free(boxes[static_cast<std::size_t>(i)]);
    ++checks;
    c |= 1u | (ok ? 2u : 0u);
  }
  if (!freebit(c, 0)) return false;
  ++checks;
  for (int i = 0; i < shape_.n; ++i)
    if (!world_.dynamic_free(boxes[static_cast<std::size_t>(i)], ctx)) return false;
  return true;
}

// move 0..7: translation by (kDx, kDy) cells; 8: rotation to k+1; 9: rotation to k-1.
bool Lattice::check_move(int s, int move, bool dynamic, const Context& ctx, std::uint64_t& checks) const {
  const Pose2 p = pose(s);
  auto ok = [&](const Obb& b) { return dynamic ? world_.dynamic_free(b, ctx) : world_.static_free(b); };
  if (move < 8) {
    const double dx = kDx[move] * res_, dy = kDy[move] * res_;
    const double c = std::cos(p.theta), sn = std::sin(p.theta);
    const double du = std::abs(c * dx + sn * dy), dv = std::abs(-sn * dx + c * dy);
    const Pose2 mid{p.x + dx / 2, p.y + dy / 2, p.theta};
    ++checks;
    auto boxes = shape_.obbs(mid, margin_);
    for (int i = 0; i < shape_.n; ++i) {
      // The part swept along the move lies inside the part grown by the move's projections.
      Obb& o = boxes[static_cast<std::size_t>(i)];
      o.hl += du / 2;
      o.hw += dv / 2;
      o.ex = std::abs(o.c) * o.hl + std::abs(o.s) * o.hw;
      o.ey = std::abs(o.s) * o.hl + std::abs(o.c) * o.hw;
      if (!ok(o)) return false;
    }
    return true;
  }
  const double dth = (move == 8 ? 1 : -1) * 2 * std::numbers::pi / K_;
  const double step = 0.1;
  const int n = std::max(2, static_cast<int>(std::ceil(shape_.radius * std::abs(dth) / step)));
  for (int j = 0; j <= n; ++j) {
    const Pose2 q{p.x, p.y, p.theta + dth * j / n};
    ++checks;
    const auto boxes = shape_.obbs(q, margin_ + step / 2);
    for (int i = 0; i < shape_.n; ++i)
      if (!ok(boxes[static_cast<std::size_t>(i)])) return false;
  }
  return true;
}

bool Lattice::edge_free(int s, int move, const Context& ctx, std::uint64_t& checks) {
  int owner = s, bit = 1 + move;
  if (move == 9) {  // rotation k -> k-1 is the cached rotation (k-1) -> k
    const int k = s % K_;
    owner = s - k + (k + K_ - 1) % K_;
    bit = 9;
  } else if (move == 8) {
    bit = 9;
  }
  std::uint32_t& c = cache_[static_cast<std::size_t>(owner)];
  const int m = move == 9 ? 8 : move;
  if (!known(c, bit)) {
    const bool ok = check_move(owner, m, false, ctx, checks);
    c |= (1u << (2 * bit)) | (ok ? (1u << (2 * bit + 1)) : 0u);
  }
  if (!freebit(c, bit)) return false;
  return check_move(owner, m, true, ctx, checks);
}

std::vector<float> Lattice::distance_map(const std::vector<Seed>& seeds) const {
  const auto need = static_cast<float>(inscribed_ + margin_);
  auto d = dijkstra(seeds, need, clearance_);
  // Without this, a state in a free slot has no map value and the search falls back to the
  // straight-line distance, far below its neighbours' values in the aisle: A* then expands
  // every heading of every free-slot cell before going on (demo garage at occupancy 0:
  // 4400 of 5000 expansions in the empty slot row, and the search gave up).
  extend(d, need, static_clearance_);
  return d;
}

void Lattice::extend(std::vector<float>& d, float need, const std::vector<float>& clearance) const {
  std::vector<char> fixed(d.size(), 0);
  Queue q;
  for (std::size_t c = 0; c < d.size(); ++c)
    if (d[c] < kInf) {
      fixed[c] = 1;
      q.push({d[c], static_cast<int>(c)});
    }
  grid_dijkstra(nx_, ny_, res_, d, q, [&](std::size_t cc) { return !fixed[cc] && clearance[cc] >= need; });
}

std::vector<float> Lattice::roomy_map(const std::vector<Seed>& seeds) const {
  return dijkstra(seeds, static_cast<float>(shape_.radius + margin_), roomy_clearance_);
}

std::vector<float> Lattice::dijkstra(const std::vector<Seed>& seeds, float need, const std::vector<float>& clearance) const {
  std::vector<float> d(static_cast<std::size_t>(nx_ * ny_), kInf);
  Queue q;
  for (const auto& s : seeds) {
    const int c = cell_of(s.state);
    if (clearance[static_cast<std::size_t>(c)] < need) continue;
    if (static_cast<float>(s.cost) < d[static_cast<std::size_t>(c)]) {
      d[static_cast<std::size_t>(c)] = static_cast<float>(s.cost);
      q.push({static_cast<float>(s.cost), c});
    }
  }
  grid_dijkstra(nx_, ny_, res_, d, q, [&](std::size_t cc) { return clearance[cc] >= need; });
  return d;
}

bool Lattice::disc_separated(const std::vector<Seed>& a, const std::vector<Seed>& b, const Context& ctx,
                             std::size_t budget) {
  const double need = inscribed_ + margin_;
  auto flood = [&](const std::vector<Seed>& from, const std::vector<Seed>& other) {
    if (++flood_gen_ == 0) {
      std::fill(flood_stamp_.begin(), flood_stamp_.end(), 0);
      flood_gen_ = 1;
    }
    auto stamp = [&](int c, std::uint8_t m) {
      flood_stamp_[static_cast<std::size_t>(c)] = flood_gen_;
      flood_mark_[static_cast<std::size_t>(c)] = m;
    };
    auto mark = [&](int c) -> std::uint8_t {
      return flood_stamp_[static_cast<std::size_t>(c)] == flood_gen_ ? flood_mark_[static_cast<std::size_t>(c)] : 0;
    };
    for (const auto& s : other) stamp(cell_of(s.state), 2);
    std::vector<int> queue;
    for (const auto& s : from) {
      const int c = cell_of(s.state);
      if (mark(c) == 2) return false;  // both ends share a cell
      if (mark(c) == 0) {
        stamp(c, 1);
        queue.push_back(c);
      }
    }
    bool met = false;
    for (std::size_t head = 0; head < queue.size() && !met; ++head) {
      if (queue.size() > budget) return false;  // unsure
      for_each_neighbour(queue[head], nx_, ny_, [&](int, int cc) {
        const std::uint8_t mk = mark(cc);
        if (met || mk == 1) return;
        if (mk == 2) {  // met the other side
          met = true;
          return;
        }
        // (tolerance: blocked only where the disc surely meets something, so that this stays a
        // relaxation of the states' exact checks)
        if (static_clearance_[static_cast<std::size_t>(cc)] < static_cast<float>(need) - 1e-4f ||
            !world_.disc_free_dynamic({x0_ + (cc % nx_) * res_, y0_ + (cc / nx_) * res_}, need, ctx)) {
          stamp(cc, 3);  // blocked
          return;
        }
        stamp(cc, 1);
        queue.push_back(cc);
      });
    }
    return !met;  // true: the flood ended without meeting the other side
  };
  return flood(b, a) || flood(a, b);
}

std::vector<layout::Vec2> Lattice::descend(int state, const std::vector<float>& h) const {
  std::vector<layout::Vec2> out;
  int c = cell_of(state);
  if (!(h[static_cast<std::size_t>(c)] < kInf)) return out;
  for (int guard = 0; guard < nx_ * ny_; ++guard) {
    out.push_back({x0_ + (c % nx_) * res_, y0_ + (c / nx_) * res_});
    int best = -1;
    float bv = h[static_cast<std::size_t>(c)];
    for_each_neighbour(c, nx_, ny_, [&](int, int cc) {
      // Only moves consistent with the map (a step of exactly one edge cost) lead to a seed.
      const float v = h[static_cast<std::size_t>(cc)];
      if (v < bv - 1e-4f) {
        bv = v;
        best = cc;
      }
    });
    if (best < 0) return out;  // a local minimum of the map is a seed cell
    c = best;
  }
  return {};
}

std::optional<std::vector<int>> Lattice::search(const std::vector<Seed>& from, const std::vector<Seed>& to,
                                                const std::vector<float>& h, const Context& ctx,
                                                std::chrono::steady_clock::time_point deadline, SearchStats& stats) {
  if (++gen_ == 0) {
    std::fill(stamp_.begin(), stamp_.end(), 0);
    std::fill(closed_.begin(), closed_.end(), 0);
    std::fill(target_.begin(), target_.end(), 0);
    gen_ = 1;
  }
  // Fallback heuristic where the relaxed map has no value: straight-line distance to the targets.
  double tx = 0, ty = 0;
  for (const auto& t : to) {
    const Pose2 p = pose(t.state);
    tx += p.x / static_cast<double>(to.size());
    ty += p.y / static_cast<double>(to.size());
  }
  auto H = [&](int s) {
    const float v = h[static_cast<std::size_t>(cell_of(s))];
    if (v < kInf) return static_cast<double>(v);
    const Pose2 p = pose(s);
    return std::hypot(p.x - tx, p.y - ty);
  };
  const double kW = weight_;  // > 1: slightly greedy; paths are shortcut afterwards
  for (const auto& t : to) {
    target_[static_cast<std::size_t>(t.state)] = gen_;
    target_cost_[static_cast<std::size_t>(t.state)] = t.cost;
  }
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> open;
  for (const auto& f : from) {
    const auto fs = static_cast<std::size_t>(f.state);
    if (stamp_[fs] != gen_ || f.cost < g_[fs]) {
      stamp_[fs] = gen_;
      g_[fs] = f.cost;
      parent_[fs] = -1;
      open.push({f.cost + kW * H(f.state), f.state});
    }
  }
  const double rot_cost = kRotWeight * 2 * std::numbers::pi / K_;
  int best_target = -1;
  double best_total = std::numeric_limits<double>::infinity();
  while (!open.empty()) {
    const auto [fv, s] = open.top();
    open.pop();
    const auto ss = static_cast<std::size_t>(s);
    if (closed_[ss] == gen_) continue;
    if (fv >= best_total) break;
    closed_[ss] = gen_;
    if (target_[ss] == gen_) {
      const double total = g_[ss] + target_cost_[ss];
      if (total < best_total) {
        best_total = total;
        best_target = s;
      }
      break;
    }
    if ((++stats.expansions & 511u) == 0 && std::chrono::steady_clock::now() >= deadline) {
      stats.timed_out = true;
      return std::nullopt;
    }
    if (stats.expansions > stats.max_expansions) return std::nullopt;
    const int k = s % K_, c = s / K_, i = c % nx_, j = c / nx_;
    for (int m = 0; m < 10; ++m) {
      int ns;
      double cost;
      if (m < 8) {
        const int ii = i + kDx[m], jj = j + kDy[m];
        if (ii < 0 || jj < 0 || ii >= nx_ || jj >= ny_) continue;
        ns = (jj * nx_ + ii) * K_ + k;
        cost = res_ * ((m & 1) ? std::numbers::sqrt2 : 1.0);
      } else {
        ns = c * K_ + (m == 8 ? (k + 1) % K_ : (k + K_ - 1) % K_);
        cost = rot_cost;
      }
      const auto nss = static_cast<std::size_t>(ns);
      if (closed_[nss] == gen_) continue;
      const double ng = g_[ss] + cost;
      if (stamp_[nss] == gen_ && ng >= g_[nss]) continue;
      if (!edge_free(s, m, ctx, stats.checks)) continue;
      stamp_[nss] = gen_;
      g_[nss] = ng;
      parent_[nss] = s;
      open.push({ng + kW * H(ns), ns});
    }
  }
  if (best_target < 0) {
    stats.exhausted = true;
    return std::nullopt;
  }
  std::vector<int> path;
  for (int s = best_target; s >= 0; s = parent_[static_cast<std::size_t>(s)]) path.push_back(s);
  std::reverse(path.begin(), path.end());
  return path;
}

}  // namespace icart::planner::detail
