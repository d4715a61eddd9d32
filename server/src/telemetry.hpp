#pragma once
// GET /api/v1/jobs/{id}/telemetry: a job's transport telemetry as stored
// (leader: measured force and its reference r; follower: measured force and
// its estimate x_ef of r) and the estimation error x_ef - r, the leader's r
// interpolated at each follower sample's clock_s.
#include <cstdint>
#include <string>
#include <vector>

#include "icart/db/store.hpp"

namespace icart::server {

/// Most samples kept per job and robot (20 Hz for 10 minutes of transport).
inline constexpr std::size_t kMaxTelemetryPerRobot = 12000;

struct ErrorSample {
  double clock_s = 0, ex = 0, ey = 0, etheta = 0;
};

/// x_ef - r for every follower sample that has leader samples on both sides
/// within max_gap_s (theta wrapped to (-pi, pi]). Rows sorted by clock_s.
std::vector<ErrorSample> estimation_error(const std::vector<db::TelemetryRow>& leader,
                                          const std::vector<db::TelemetryRow>& follower,
                                          double max_gap_s = 0.5);

/// The response body.
std::string telemetry_json(std::int64_t job_id, const std::vector<db::TelemetryRow>& rows);

}  // namespace icart::server
