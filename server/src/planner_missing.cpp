// Used only while the planner module is not built: every plan fails with a
// clear reason, so jobs are never dispatched without a real plan.
#include "icart/server/server.hpp"

namespace icart::server {
namespace {
class MissingPlanner final : public JobPlanner {
 public:
  PlanOutput plan(const PlanInput&) override {
    PlanOutput o;
    o.status = PlanOutput::Status::invalid_input;
    o.reason = "planner module not built";
    return o;
  }
  void release(std::int64_t) override {}
  void set_parked(const std::string&, const std::optional<api::CarDims>&) override {}
};
}  // namespace
std::unique_ptr<JobPlanner> make_planner_adapter(const layout::Layout&) {
  return std::make_unique<MissingPlanner>();
}
}  // namespace icart::server
