#pragma once
// Plane geometry shared by the layout, the planner, the server and the simulator.
// World frame in metres; angles in radians, counter-clockwise; a pose is a
// centre plus a heading along the object's long axis.
#include <array>
#include <cmath>

namespace icart::layout {

/// A point or vector in the garage plane (m).
struct Vec2 {
  double x = 0.0;
  double y = 0.0;
};

/// A planar pose: centre (m) and heading theta (rad, CCW from +x).
struct Pose2 {
  double x = 0.0;
  double y = 0.0;
  double theta = 0.0;
};

/// An oriented rectangle: centre pose, `length` along the heading, `width` across it.
struct Box {
  Pose2 pose;
  double length = 0.0;
  double width = 0.0;
};

/// Wraps an angle into (-pi, pi].
double wrap_angle(double a);

/// `b` expressed in the world frame when given in `a`'s frame (a ⊕ b).
Pose2 compose(const Pose2& a, const Pose2& b);

/// The four corners of `b`, counter-clockwise.
std::array<Vec2, 4> corners(const Box& b);

/// `b` grown by `margin` on every side (negative margins shrink it).
Box inflated(const Box& b, double margin);

/// True when the interiors of `a` and `b` intersect (separating-axis test).
/// Boxes that only touch along an edge or at a corner do not overlap.
/// About 15 ns; real-time safe.
bool overlaps(const Box& a, const Box& b);

/// True when `b` lies inside the axis-aligned rectangle [min, max] (touching allowed).
bool inside(const Box& b, const Vec2& min, const Vec2& max);

}  // namespace icart::layout
