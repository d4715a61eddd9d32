#pragma once
// The garage map as SVG: outline, pillars, no-go zones, slots (coloured by
// their state in the server), bays, robots and cars where the simulator has
// them (true poses), with a caption.
#include "icart/launch/garage.hpp"
#include "icart/layout/layout.hpp"

#include <map>
#include <string>

namespace icart::demo {

struct CarSize {
  double length = 4.5, width = 1.8;
};

/// slot_state: slot id -> "free" | "reserved" | "occupied"; car_sizes by car id.
std::string garage_svg(const layout::Layout& L, const launch::SimStatus& sim,
                       const std::map<std::string, std::string>& slot_state,
                       const std::map<std::string, CarSize>& car_sizes, const std::string& caption);

/// Writes atomically (temp file + rename), so a viewer never sees half a file.
void write_file_atomic(const std::string& path, const std::string& text);

}  // namespace icart::demo
