#pragma once
// OMPL SE(2) RRTConnect (internal): the fallback when the lattice finds nothing and the
// benchmark's plain-defaults baseline.
#include <optional>
#include <vector>

#include "path.hpp"

namespace icart::planner::detail {

struct RrtSettings {
  bool defaults = false;   ///< true: OMPL's default range and checking resolution
  double range = 2.0;      ///< m, when not defaults
  double resolution = 0.05;  ///< m of state distance between checks, when not defaults
};

/// Plans a->b with the checker's pose test as OMPL's state validity checker, until the
/// deadline. Returns the raw OMPL path (not simplified).
std::optional<std::vector<Pose2>> rrt_connect(const Pose2& a, const Pose2& b, Checker& check, const RrtSettings& s,
                                              Clock::time_point deadline);

}  // namespace icart::planner::detail
