#pragma once
// The garage as the server sees it, loaded through icart::layout (the one
// parser of garage files) and converted to the server's row types.
#include <string>
#include <utility>
#include <vector>

#include "icart/api/messages.hpp"
#include "icart/db/store.hpp"
#include "icart/layout/layout.hpp"

namespace icart::server {

struct RobotSpec {
  std::string id;
  api::Pose2 home;
};

struct GarageModel {
  layout::Layout layout;
  std::string name;
  double width_m = 0, length_m = 0;
  std::vector<db::SlotRow> slots;     ///< geometry only (state lives in the DB)
  std::vector<db::BayRow> bays;
  std::vector<RobotSpec> robots;
  std::vector<std::pair<std::string, std::string>> pairs;

  const db::SlotRow* slot(const std::string& id) const;
  const db::BayRow* bay(const std::string& id) const;
  const RobotSpec* robot(const std::string& id) const;
  /// The car fits the slot: its body within the slot rectangle, and within
  /// the largest car the garage's robots can carry.
  bool fits(const db::SlotRow& s, const api::CarDims& c) const;
  bool carriable(const api::CarDims& c) const;
};

/// Loads a garage file. Throws std::runtime_error (layout::LayoutError) with
/// a message naming the file, line and field.
GarageModel load_garage(const std::string& path);

inline api::Pose2 to_api(const layout::Pose2& p) { return {p.x, p.y, p.theta}; }
inline layout::Pose2 to_layout(const api::Pose2& p) { return {p.x, p.y, p.theta}; }

}  // namespace icart::server
