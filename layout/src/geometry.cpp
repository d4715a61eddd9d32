#include "icart/layout/geometry.hpp"

#include <algorithm>
#include <numbers>

namespace icart::layout {

double wrap_angle(double a) {
  a = std::remainder(a, 2.0 * std::numbers::pi);
  if (a <= -std::numbers::pi) a += 2.0 * std::numbers::pi;
  return a;
}

Pose2 compose(const Pose2& a, const Pose2& b) {
  const double c = std::cos(a.theta), s = std::sin(a.theta);
  return {a.x + c * b.x - s * b.y, a.y + s * b.x + c * b.y, a.theta + b.theta};
}

std::array<Vec2, 4> corners(const Box& b) {
  const double c = std::cos(b.pose.theta), s = std::sin(b.pose.theta);
  const double hl = b.length / 2, hw = b.width / 2;
  auto pt = [&](double u, double v) { return Vec2{b.pose.x + c * u - s * v, b.pose.y + s * u + c * v}; };
  return {pt(hl, hw), pt(-hl, hw), pt(-hl, -hw), pt(hl, -hw)};
}

Box inflated(const Box& b, double margin) {
  return {b.pose, std::max(0.0, b.length + 2 * margin), std::max(0.0, b.width + 2 * margin)};
}

bool overlaps(const Box& a, const Box& b) {
  const double ca = std::cos(a.pose.theta), sa = std::sin(a.pose.theta);
  const double cb = std::cos(b.pose.theta), sb = std::sin(b.pose.theta);
  const double dx = b.pose.x - a.pose.x, dy = b.pose.y - a.pose.y;
  const double ha = a.length / 2, wa = a.width / 2, hb = b.length / 2, wb = b.width / 2;
  // Axes: a.u=(ca,sa), a.v=(-sa,ca), b.u=(cb,sb), b.v=(-sb,cb).
  const double uu = ca * cb + sa * sb;   // a.u . b.u
  const double uv = -ca * sb + sa * cb;  // a.u . b.v
  const double vu = -sa * cb + ca * sb;  // a.v . b.u
  const double vv = sa * sb + ca * cb;   // a.v . b.v
  // Separation on a's axes; overlaps thinner than 1 nm count as touching (rounding in files).
  constexpr double eps = 1e-9;
  if (std::abs(dx * ca + dy * sa) >= ha + hb * std::abs(uu) + wb * std::abs(uv) - eps) return false;
  if (std::abs(-dx * sa + dy * ca) >= wa + hb * std::abs(vu) + wb * std::abs(vv) - eps) return false;
  // Separation on b's axes.
  if (std::abs(dx * cb + dy * sb) >= hb + ha * std::abs(uu) + wa * std::abs(vu) - eps) return false;
  if (std::abs(-dx * sb + dy * cb) >= wb + ha * std::abs(uv) + wa * std::abs(vv) - eps) return false;
  return true;
}

bool inside(const Box& b, const Vec2& min, const Vec2& max) {
  constexpr double eps = 1e-9;
  for (const auto& p : corners(b)) {
    if (p.x < min.x - eps || p.y < min.y - eps || p.x > max.x + eps || p.y > max.y + eps) return false;
  }
  return true;
}

}  // namespace icart::layout
