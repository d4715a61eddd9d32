#include "garage_model.hpp"

#include <algorithm>

namespace icart::server {

const db::SlotRow* GarageModel::slot(const std::string& id) const {
  for (const auto& s : slots) {
    if (s.id == id) return &s;
  }
  return nullptr;
}
const db::BayRow* GarageModel::bay(const std::string& id) const {
  for (const auto& b : bays) {
    if (b.id == id) return &b;
  }
  return nullptr;
}
const RobotSpec* GarageModel::robot(const std::string& id) const {
  for (const auto& r : robots) {
    if (r.id == id) return &r;
  }
  return nullptr;
}
bool GarageModel::carriable(const api::CarDims& c) const {
  return c.length_m <= layout.max_car.length && c.width_m <= layout.max_car.width;
}
bool GarageModel::fits(const db::SlotRow& s, const api::CarDims& c) const {
  return c.length_m <= s.length_m && c.width_m <= s.width_m;
}

GarageModel load_garage(const std::string& path) {
  GarageModel g;
  g.layout = layout::load_layout(path);
  const auto& L = g.layout;
  g.name = L.name;
  g.width_m = L.outline_max.x - L.outline_min.x;
  g.length_m = L.outline_max.y - L.outline_min.y;
  for (const auto& s : L.slots) {
    db::SlotRow r;
    r.id = s.id;
    r.pose = to_api(s.pose);
    r.length_m = s.length;
    r.width_m = s.width;
    g.slots.push_back(r);
  }
  for (const auto& b : L.bays) {
    const char* kind = b.kind == layout::Bay::Kind::Entry  ? "entry"
                       : b.kind == layout::Bay::Kind::Exit ? "exit"
                                                           : "both";
    g.bays.push_back(db::BayRow{b.id, kind, to_api(b.pose)});
  }
  for (const auto& r : L.robots) g.robots.push_back(RobotSpec{r.id, to_api(L.home_of(r.id))});
  for (const auto& p : L.pairs) g.pairs.emplace_back(p.robots[0], p.robots[1]);
  return g;
}

}  // namespace icart::server
