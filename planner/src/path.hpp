#pragma once
// Paths (internal): SE(2) polylines, their dense checks, shortcutting, the FCL sweep and
// time parameterisation.
#include <array>
#include <chrono>
#include <cstdint>
#include <vector>

#include "icart/layout/layout.hpp"
#include "icart/layout/trajectory.hpp"
#include "world.hpp"

namespace icart::planner::detail {

using Clock = std::chrono::steady_clock;

/// Dense checks of poses and straight SE(2) segments against the fast world.
struct Checker {
  const FastWorld* world = nullptr;
  const Shape* shape = nullptr;
  const Context* ctx = nullptr;
  double margin = 0.05;
  double step = 0.05;  ///< max footprint point travel between checked poses
  std::uint64_t checks = 0;
  bool pose_free(const Pose2& q);
  /// Straight segment a->b (theta by the shortest turn), coarse-to-fine so that
  /// collisions are found early.
  bool segment_free(const Pose2& a, const Pose2& b);
};

/// Number of checks that keeps point travel between poses under `step` along a->b.
int samples_for(const Pose2& a, const Pose2& b, double radius, double step);
/// Pose at fraction u of the straight segment a->b (shortest turn).
Pose2 lerp(const Pose2& a, const Pose2& b, double u);

/// Removes collinear vertices, then greedily replaces runs by the longest straight valid
/// segment (binary search per vertex). The result's segments have all been checked.
std::vector<Pose2> shortcut(const std::vector<Pose2>& path, Checker& check, Clock::time_point deadline);

/// Centre path length (m).
double path_length(const std::vector<Pose2>& path);

/// Dense FCL sweep: every segment sampled at `step` point travel, footprint grown by
/// `margin`. Returns false at the first collision. Counts checks.
bool fcl_valid(const FclWorld& fcl, const Shape& shape, const Context& ctx, const std::vector<Pose2>& path,
               double margin, double step, std::uint64_t& checks);

/// Motion limits of one footprint.
struct Limits {
  double v, a, w, alpha;
};

/// A rigidly attached point's trajectory: the carrier's trajectory composed with `offset`.
layout::Trajectory attached(const layout::Trajectory& carrier, const Pose2& offset);

/// A single pose as a one-sample trajectory at time t.
layout::Trajectory standing(const Pose2& p, double t, double dt);

}  // namespace icart::planner::detail

namespace icart::planner::detail {

/// Time law along a polyline that does not stop at every vertex: constant velocity along
/// each straight piece, and at each vertex a raised-cosine blend of the velocity from one
/// piece's to the next over tau = pi/2 * max(|dv|/a, |dw|/alpha), so that speed stays
/// within the limits (a blend's velocity is a convex combination of its ends'), the
/// acceleration is continuous and bounded, and the motion leaves the polyline only inside
/// the blend windows (cutting the corner) and rejoins it exactly. Vertices marked `stop`
/// (and both ends) are passed at rest. Speeds are lowered where a piece is too short for
/// its two half-blends.
class TimedPath {
 public:
  TimedPath(const std::vector<Pose2>& path, const std::vector<bool>& stop, const Limits& lim);
  double duration() const { return duration_; }
  /// State at t in [0, duration] (clamped).
  void eval(double t, layout::TrajectorySample& s) const;
  /// A corner blend: where the motion leaves the polyline (to be validated).
  struct Blend {
    std::size_t vertex;  ///< index into the path given to the constructor
    double t0, t1;
  };
  const std::vector<Blend>& corner_blends() const { return blends_; }
  /// Samples every dt from t0 (last sample at rest on the final pose).
  layout::Trajectory sampled(double t0, double dt) const;

 private:
  struct Piece {
    double start = 0;
    std::vector<std::array<double, 3>> q;   // unwrapped vertices
    std::vector<std::array<double, 3>> V;   // V[k]: velocity on segment k (k = 1..m), V[0] = V[m+1] = 0
    std::vector<double> tau, tv;            // per vertex: blend duration, virtual passing time
    double T = 0;
  };
  std::vector<Piece> pieces_;
  std::vector<Blend> blends_;
  double duration_ = 0;
};

}  // namespace icart::planner::detail
