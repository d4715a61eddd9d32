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

namespace {

// Raised-cosine rest-to-rest profile for progress 0..1 with limits V (1/s), A (1/s^2).
struct Profile {
  double vp = 0, ta = 0, tc = 0;
  double T() const { return 2 * ta + tc; }
  static Profile make(double V, double A) {
    Profile p;
    p.vp = V;
    p.ta = std::numbers::pi * V / (2 * A);
    double dist_ramps = p.vp * p.ta;  // two ramps cover vp*ta/2 each
    if (dist_ramps > 1.0) {
      p.vp = std::sqrt(2 * A / std::numbers::pi);
      p.ta = std::numbers::pi * p.vp / (2 * A);
      dist_ramps = 1.0;
    }
    p.tc = (1.0 - dist_ramps) / p.vp;
    return p;
  }
  // u, du/dt, d2u/dt2 at t in [0, T].
  void eval(double t, double& u, double& du, double& ddu) const {
    const double w = std::numbers::pi / ta;
    auto up = [&](double tt, double& s, double& v, double& a) {
      s = vp / 2 * (tt - std::sin(w * tt) / w);
      v = vp / 2 * (1 - std::cos(w * tt));
      a = vp / 2 * w * std::sin(w * tt);
    };
    t = std::clamp(t, 0.0, T());
    if (t <= ta) {
      up(t, u, du, ddu);
    } else if (t <= ta + tc) {
      u = vp * ta / 2 + vp * (t - ta);
      du = vp;
      ddu = 0;
    } else {
      double s, v, a;
      up(T() - t, s, v, a);
      u = 1 - s;
      du = v;
      ddu = -a;
    }
  }
};

}  // namespace

layout::Trajectory time_parameterise(const std::vector<Pose2>& path, const Limits& lim, double t0, double dt) {
  struct Piece {
    Pose2 a;
    double dx, dy, dth;
    Profile prof;
    double start;
  };
  std::vector<Piece> pieces;
  double t = t0;
  double theta = path.empty() ? 0 : path.front().theta;
  for (std::size_t i = 1; i < path.size(); ++i) {
    const double dx = path[i].x - path[i - 1].x, dy = path[i].y - path[i - 1].y;
    const double dth = wrap_angle(path[i].theta - path[i - 1].theta);
    const double d = std::hypot(dx, dy);
    if (d < 1e-9 && std::abs(dth) < 1e-9) continue;
    double V = 1e9, A = 1e9;
    if (d > 1e-9) {
      V = std::min(V, lim.v / d);
      A = std::min(A, lim.a / d);
    }
    if (std::abs(dth) > 1e-9) {
      V = std::min(V, lim.w / std::abs(dth));
      A = std::min(A, lim.alpha / std::abs(dth));
    }
    Piece p{{path[i - 1].x, path[i - 1].y, theta}, dx, dy, dth, Profile::make(V, A), t};
    theta += dth;
    t += p.prof.T();
    pieces.push_back(p);
  }
  layout::Trajectory tr;
  tr.dt = dt;
  const double t_end = t;
  const int n = static_cast<int>(std::ceil((t_end - t0) / dt - 1e-9));
  std::size_t pi = 0;
  for (int k = 0; k <= n; ++k) {
    const double tk = t0 + k * dt;
    layout::TrajectorySample s;
    s.t = tk;
    if (pieces.empty()) {
      s.x = path.empty() ? 0 : path.front().x;
      s.y = path.empty() ? 0 : path.front().y;
      s.theta = theta;
    } else {
      while (pi + 1 < pieces.size() && tk >= pieces[pi + 1].start) ++pi;
      const Piece& p = pieces[pi];
      double u, du, ddu;
      p.prof.eval(tk - p.start, u, du, ddu);
      s.x = p.a.x + u * p.dx;
      s.y = p.a.y + u * p.dy;
      s.theta = p.a.theta + u * p.dth;
      s.vx = du * p.dx;
      s.vy = du * p.dy;
      s.omega = du * p.dth;
      s.ax = ddu * p.dx;
      s.ay = ddu * p.dy;
      s.alpha = ddu * p.dth;
    }
    tr.samples.push_back(s);
  }
  // The last sample sits at rest on the final pose.
  if (!tr.samples.empty() && !path.empty()) {
    auto& b = tr.samples.back();
    b.x = path.back().x;
    b.y = path.back().y;
    b.theta = theta;
    b.vx = b.vy = b.omega = b.ax = b.ay = b.alpha = 0;
  }
  return tr;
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
