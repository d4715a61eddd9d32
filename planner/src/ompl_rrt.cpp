#include "ompl_rrt.hpp"

#include <ompl/base/PlannerTerminationCondition.h>
#include <ompl/base/spaces/SE2StateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>

namespace icart::planner::detail {

namespace ob = ompl::base;
namespace og = ompl::geometric;

std::optional<std::vector<Pose2>> rrt_connect(const Pose2& a, const Pose2& b, Checker& check, const RrtSettings& s,
                                              Clock::time_point deadline) {
  ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
  const auto& L = check.world->layout();
  auto space = std::make_shared<ob::SE2StateSpace>();
  ob::RealVectorBounds bounds(2);
  bounds.setLow(0, L.outline_min.x);
  bounds.setLow(1, L.outline_min.y);
  bounds.setHigh(0, L.outline_max.x);
  bounds.setHigh(1, L.outline_max.y);
  space->setBounds(bounds);
  og::SimpleSetup ss(space);
  ss.setStateValidityChecker([&check](const ob::State* st) {
    const auto* se2 = st->as<ob::SE2StateSpace::StateType>();
    return check.pose_free({se2->getX(), se2->getY(), se2->getYaw()});
  });
  auto si = ss.getSpaceInformation();
  auto planner = std::make_shared<og::RRTConnect>(si);
  if (!s.defaults) {
    // Defaults bite in a garage (docs/planner.md): range 20% and resolution 1% of the extent.
    si->setStateValidityCheckingResolution(s.resolution / space->getMaximumExtent());
    planner->setRange(s.range);
  }
  ss.setPlanner(planner);
  ob::ScopedState<ob::SE2StateSpace> start(space), goal(space);
  start->setXY(a.x, a.y);
  start->setYaw(layout::wrap_angle(a.theta));
  goal->setXY(b.x, b.y);
  goal->setYaw(layout::wrap_angle(b.theta));
  ss.setStartAndGoalStates(start, goal);
  const auto status = ss.solve(ob::PlannerTerminationCondition([deadline] { return Clock::now() >= deadline; }));
  if (status != ob::PlannerStatus::EXACT_SOLUTION) return std::nullopt;
  std::vector<Pose2> out;
  for (const auto* st : ss.getSolutionPath().getStates()) {
    const auto* se2 = st->as<ob::SE2StateSpace::StateType>();
    out.push_back({se2->getX(), se2->getY(), se2->getYaw()});
  }
  if (out.size() < 2) return std::nullopt;
  // OMPL interpolates theta the short way too; keep the exact end poses.
  out[0] = a;
  out[out.size() - 1] = b;
  return out;
}

}  // namespace icart::planner::detail
