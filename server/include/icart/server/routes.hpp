#pragma once
// The REST routes the server serves, for docs and the OpenAPI test.
#include <string>
#include <vector>

namespace icart::server {

struct RouteInfo {
  std::string method;  ///< GET, POST or DELETE
  std::string path;    ///< OpenAPI template, e.g. /api/v1/jobs/{id}
  std::string role;    ///< least role needed: "", viewer, operator or admin
};

/// Every route, in a fixed order.
const std::vector<RouteInfo>& routes();

}  // namespace icart::server
