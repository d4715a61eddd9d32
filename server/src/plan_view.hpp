#pragma once
// GET /api/v1/jobs/{id}/plan: the planned paths of a job under way, for
// maps (robot paths of approach, dock and return; the car's path of the
// transport), decimated to at most kMaxPlanPoints points per path.
#include <string>

#include "icart/api/messages.hpp"
#include "icart/server/job_planner.hpp"

namespace icart::server {

inline constexpr std::size_t kMaxPlanPoints = 300;

std::string plan_json(const api::JobView& job, const PlanOutput& plan);

}  // namespace icart::server
