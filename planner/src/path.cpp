#include "path.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cmath>
#include <numbers>

namespace icart::planner::detail {

using layout::wrap_angle;

int samples_for(const Pose2& a, const Pose2& b, double radius, double step) {
  const double travel = std::hypot(b.x - a.x, b.y - a.y) + radius * std::abs(wrap_angle(b.theta - a.theta));
  return std::max(1, static_cast<int>(std::ceil(travel / step)));
}

Pose2 lerp(const Pose2& a, const Pose2& b, double u) {
  return {a.x + u * (b.x - a.x), a.y + u * (b.y - a.y), a.theta + u * wrap_angle(b.theta - a.theta)};
}

bool Checker::pose_free(const Pose2& q) {
  ++checks;
  const auto boxes = shape->obbs(q, margin);
  for (int i = 0; i < shape->n; ++i)
    if (!world->free(boxes[static_cast<std::size_t>(i)], *ctx)) return false;
  return true;
}

bool Checker::segment_free(const Pose2& a, const Pose2& b) {
  const int n = samples_for(a, b, shape->radius, step);
  if (!pose_free(a) || !pose_free(b)) return false;
  // Coarse to fine: odd multiples of each power-of-two stride, largest stride first, so
  // every interior sample is visited once and a collision mid-segment is found early.
  int stride = 1;
  while (stride * 2 < n) stride *= 2;
  for (; stride >= 1; stride /= 2)
    for (int k = stride; k < n; k += 2 * stride)
      if (!pose_free(lerp(a, b, static_cast<double>(k) / n))) return false;
  return true;
}

double path_length(const std::vector<Pose2>& p) {
  double L = 0;
  for (std::size_t i = 1; i < p.size(); ++i) L += std::hypot(p[i].x - p[i - 1].x, p[i].y - p[i - 1].y);
  return L;
}

std::vector<Pose2> shortcut(const std::vector<Pose2>& path, Checker& check, Clock::time_point deadline) {
  if (path.size() <= 2) return path;
  // 1. Drop vertices on a straight run (same heading, same direction of travel).
  std::vector<Pose2> v{path.front()};
  for (std::size_t i = 1; i + 1 < path.size(); ++i) {
    const Pose2& a = v.back();
    const Pose2& b = path[i];
    const Pose2& c = path[i + 1];
    const double cross = (b.x - a.x) * (c.y - b.y) - (b.y - a.y) * (c.x - b.x);
    const double dot = (b.x - a.x) * (c.x - b.x) + (b.y - a.y) * (c.y - b.y);
    const bool same_heading = std::abs(wrap_angle(b.theta - a.theta)) < 1e-9 && std::abs(wrap_angle(c.theta - b.theta)) < 1e-9;
    const bool translating = std::hypot(b.x - a.x, b.y - a.y) > 1e-9 && std::hypot(c.x - b.x, c.y - b.y) > 1e-9;
    if (same_heading && translating && std::abs(cross) < 1e-9 && dot > 0) continue;
    if (std::hypot(b.x - a.x, b.y - a.y) < 1e-12 && std::abs(wrap_angle(b.theta - a.theta)) < 1e-12) continue;
    v.push_back(b);
  }
  v.push_back(path.back());
  // 2. Greedy: from each kept vertex jump to the farthest vertex reachable in a straight line.
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<Pose2> out{v.front()};
    std::size_t i = 0;
    while (i + 1 < v.size()) {
      std::size_t best = i + 1;
      if (Clock::now() < deadline) {
        if (check.segment_free(v[i], v.back())) {
          best = v.size() - 1;
        } else {
          std::size_t lo = i + 1, hi = v.size() - 1;  // lo reachable (original edge), hi not
          while (hi - lo > 1) {
            const std::size_t mid = (lo + hi) / 2;
            if (check.segment_free(v[i], v[mid])) lo = mid;
            else hi = mid;
          }
          best = lo;
        }
      }
      out.push_back(v[best]);
      i = best;
    }
    if (out.size() == v.size()) break;
    v = std::move(out);
  }
  return v;
}

bool fcl_valid(const FclWorld& fcl, const Shape& shape, const Context& ctx, const std::vector<Pose2>& path,
               double margin, double step, std::uint64_t& checks) {
  auto pose_ok = [&](const Pose2& q) {
    const auto boxes = shape.at(q, margin);
    for (int i = 0; i < shape.n; ++i) {
      ++checks;
      if (fcl.collides(boxes[static_cast<std::size_t>(i)], ctx)) {
        if (std::getenv("ICART_PLANNER_DEBUG"))
          std::fprintf(stderr, "fcl_valid: collision at (%.3f, %.3f, %.3f) part %d\n", q.x, q.y, q.theta, i);
        return false;
      }
    }
    return true;
  };
  if (path.empty()) return false;
  if (!pose_ok(path.front())) return false;
  for (std::size_t i = 1; i < path.size(); ++i) {
    const int n = samples_for(path[i - 1], path[i], shape.radius, step);
    for (int k = 1; k <= n; ++k)
      if (!pose_ok(lerp(path[i - 1], path[i], static_cast<double>(k) / n))) return false;
  }
  return true;
}

layout::Trajectory attached(const layout::Trajectory& carrier, const Pose2& o) {
  layout::Trajectory tr;
  tr.dt = carrier.dt;
  for (const auto& c : carrier.samples) {
    const double cs = std::cos(c.theta), sn = std::sin(c.theta);
    const double rx = cs * o.x - sn * o.y, ry = sn * o.x + cs * o.y;  // offset in world axes
    layout::TrajectorySample s;
    s.t = c.t;
    s.x = c.x + rx;
    s.y = c.y + ry;
    s.theta = c.theta + o.theta;
    s.vx = c.vx - c.omega * ry;
    s.vy = c.vy + c.omega * rx;
    s.omega = c.omega;
    s.ax = c.ax - c.alpha * ry - c.omega * c.omega * rx;
    s.ay = c.ay + c.alpha * rx - c.omega * c.omega * ry;
    s.alpha = c.alpha;
    tr.samples.push_back(s);
  }
  return tr;
}

layout::Trajectory standing(const Pose2& p, double t, double dt) {
  layout::Trajectory tr;
  tr.dt = dt;
  layout::TrajectorySample s;
  s.t = t;
  s.x = p.x;
  s.y = p.y;
  s.theta = p.theta;
  tr.samples.push_back(s);
  return tr;
}

}  // namespace icart::planner::detail

namespace icart::planner::detail {

TimedPath::TimedPath(const std::vector<Pose2>& path, const std::vector<bool>& stop, const Limits& lim) {
  // Unwrap theta and drop repeated vertices, remembering original indices.
  std::vector<std::array<double, 3>> q;
  std::vector<std::size_t> idx;
  std::vector<bool> st;
  for (std::size_t i = 0; i < path.size(); ++i) {
    std::array<double, 3> p{path[i].x, path[i].y, path[i].theta};
    if (!q.empty()) {
      p[2] = q.back()[2] + wrap_angle(path[i].theta - q.back()[2]);
      if (std::hypot(p[0] - q.back()[0], p[1] - q.back()[1]) < 1e-9 && std::abs(p[2] - q.back()[2]) < 1e-9) {
        if (i < stop.size() && stop[i]) st.back() = true;
        continue;
      }
    }
    q.push_back(p);
    idx.push_back(i);
    st.push_back(i < stop.size() && stop[i]);
  }
  double t = 0;
  std::size_t first = 0;
  auto make_piece = [&](std::size_t a, std::size_t b) {  // vertices a..b
    Piece pc;
    pc.start = t;
    pc.q.assign(q.begin() + static_cast<long>(a), q.begin() + static_cast<long>(b) + 1);
    const std::size_t m = b - a;  // segments
    std::vector<double> u(m + 1, 0.0), len(m + 1, 0.0), rot(m + 1, 0.0);
    for (std::size_t k = 1; k <= m; ++k) {
      len[k] = std::hypot(pc.q[k][0] - pc.q[k - 1][0], pc.q[k][1] - pc.q[k - 1][1]);
      rot[k] = std::abs(pc.q[k][2] - pc.q[k - 1][2]);
      u[k] = 1e9;
      if (len[k] > 1e-12) u[k] = std::min(u[k], lim.v / len[k]);
      if (rot[k] > 1e-12) u[k] = std::min(u[k], lim.w / rot[k]);
    }
    pc.V.assign(m + 2, {0, 0, 0});
    pc.tau.assign(m + 1, 0);
    pc.tv.assign(m + 1, 0);
    for (int iter = 0; iter < 200; ++iter) {
      for (std::size_t k = 1; k <= m; ++k)
        for (int c = 0; c < 3; ++c) pc.V[k][static_cast<std::size_t>(c)] = u[k] * (pc.q[k][static_cast<std::size_t>(c)] - pc.q[k - 1][static_cast<std::size_t>(c)]);
      for (std::size_t k = 0; k <= m; ++k) {
        const double dx = pc.V[k + 1][0] - pc.V[k][0], dy = pc.V[k + 1][1] - pc.V[k][1], dw = pc.V[k + 1][2] - pc.V[k][2];
        pc.tau[k] = std::numbers::pi / 2 * std::max(std::hypot(dx, dy) / lim.a, std::abs(dw) / lim.alpha);
      }
      bool ok = true;
      for (std::size_t k = 1; k <= m; ++k)
        if (1.0 / u[k] < (pc.tau[k - 1] + pc.tau[k]) / 2 - 1e-12) {
          u[k] *= 0.9;
          ok = false;
        }
      if (ok) break;
    }
    pc.tv[0] = pc.tau[0] / 2;
    for (std::size_t k = 1; k <= m; ++k) pc.tv[k] = pc.tv[k - 1] + 1.0 / u[k];
    pc.T = pc.tv[m] + pc.tau[m] / 2;
    for (std::size_t k = 1; k < m; ++k)
      blends_.push_back({idx[a + k], t + pc.tv[k] - pc.tau[k] / 2, t + pc.tv[k] + pc.tau[k] / 2});
    t += pc.T;
    pieces_.push_back(std::move(pc));
  };
  for (std::size_t i = 1; i < q.size(); ++i)
    if (st[i] || i + 1 == q.size()) {
      make_piece(first, i);
      first = i;
    }
  if (q.size() == 1) {
    Piece pc;
    pc.q = q;
    pc.V.assign(2, {0, 0, 0});
    pc.tau.assign(1, 0);
    pc.tv.assign(1, 0);
    pieces_.push_back(pc);
  }
  duration_ = t;
}

void TimedPath::eval(double t, layout::TrajectorySample& s) const {
  t = std::clamp(t, 0.0, duration_);
  std::size_t p = 0;
  while (p + 1 < pieces_.size() && t >= pieces_[p + 1].start) ++p;
  const Piece& pc = pieces_[p];
  const double tl = std::clamp(t - pc.start, 0.0, pc.T);
  const std::size_t m = pc.q.size() - 1;
  std::array<double, 3> pos{}, vel{}, acc{};
  bool done = false;
  for (std::size_t k = 0; k <= m && !done; ++k) {
    const double b0 = pc.tv[k] - pc.tau[k] / 2, b1 = pc.tv[k] + pc.tau[k] / 2;
    if (tl >= b0 && tl <= b1 && pc.tau[k] > 0) {
      const double sb = tl - b0, tau = pc.tau[k], w = std::numbers::pi / tau;
      for (std::size_t c = 0; c < 3; ++c) {
        const double v0 = pc.V[k][c], dv = pc.V[k + 1][c] - v0;
        pos[c] = pc.q[k][c] - v0 * tau / 2 + v0 * sb + dv / 2 * (sb - std::sin(w * sb) / w);
        vel[c] = v0 + dv / 2 * (1 - std::cos(w * sb));
        acc[c] = dv / 2 * w * std::sin(w * sb);
      }
      done = true;
    } else if (k < m && tl > b1 && tl < pc.tv[k + 1] - pc.tau[k + 1] / 2) {
      for (std::size_t c = 0; c < 3; ++c) {
        pos[c] = pc.q[k][c] + pc.V[k + 1][c] * (tl - pc.tv[k]);
        vel[c] = pc.V[k + 1][c];
        acc[c] = 0;
      }
      done = true;
    }
  }
  if (!done) pos = tl <= pc.tv[0] ? pc.q.front() : pc.q.back();
  s.t = t;
  s.x = pos[0];
  s.y = pos[1];
  s.theta = pos[2];
  s.vx = vel[0];
  s.vy = vel[1];
  s.omega = vel[2];
  s.ax = acc[0];
  s.ay = acc[1];
  s.alpha = acc[2];
}

layout::Trajectory TimedPath::sampled(double t0, double dt) const {
  layout::Trajectory tr;
  tr.dt = dt;
  const int n = static_cast<int>(std::ceil(duration_ / dt - 1e-9));
  for (int k = 0; k <= n; ++k) {
    layout::TrajectorySample s;
    eval(k * dt, s);
    s.t = t0 + k * dt;
    tr.samples.push_back(s);
  }
  auto& b = tr.samples.back();
  eval(duration_, b);
  b.t = t0 + n * dt;
  b.vx = b.vy = b.omega = b.ax = b.ay = b.alpha = 0;
  return tr;
}

}  // namespace icart::planner::detail
