#include "icart/planner/reservations.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace icart::planner {

using layout::Box;

double Reservation::begin() const { return std::min(hold_from, trajectory.start_time()); }
double Reservation::end() const { return std::max(hold_until, trajectory.end_time()); }

std::vector<Box> Reservation::at(double t) const {
  std::vector<Box> out;
  if (trajectory.empty() || t < begin() || t > end()) return out;
  const auto s = layout::sample(trajectory, t);
  for (const auto& b : footprint) out.push_back({layout::compose(s.pose, b.pose), b.length, b.width});
  return out;
}

ReservationTable::ReservationTable(double check_dt, double margin) : dt_(check_dt), margin_(margin) {
  if (!(check_dt > 0) || !(margin >= 0)) throw std::invalid_argument("ReservationTable: check_dt must be > 0 and margin >= 0");
}

namespace {
struct Span {
  double x0, y0, x1, y1;
};
// Conservative spatial extent of a reservation over its whole life.
Span extent(const Reservation& r) {
  Span s{1e18, 1e18, -1e18, -1e18};
  double reach = 0;
  for (const auto& b : r.footprint) reach = std::max(reach, std::hypot(b.pose.x, b.pose.y) + std::hypot(b.length, b.width) / 2);
  for (const auto& p : r.trajectory.samples) {
    s.x0 = std::min(s.x0, p.x - reach);
    s.y0 = std::min(s.y0, p.y - reach);
    s.x1 = std::max(s.x1, p.x + reach);
    s.y1 = std::max(s.y1, p.y + reach);
  }
  return s;
}
bool meet(const Span& a, const Span& b, double m) {
  return a.x0 - m < b.x1 && b.x0 - m < a.x1 && a.y0 - m < b.y1 && b.y0 - m < a.y1;
}
}  // namespace

std::optional<Conflict> ReservationTable::first_conflict(const Reservation& c, const std::string& ignore_job) const {
  if (c.trajectory.empty()) return std::nullopt;
  const Span cs = extent(c);
  std::vector<const Reservation*> near;
  for (const auto& e : entries_)
    if (e.job_id != ignore_job && meet(cs, extent(e), margin_) && e.begin() <= c.end() && c.begin() <= e.end())
      near.push_back(&e);
  if (near.empty()) return std::nullopt;
  const double t0 = c.begin();
  const double t1 = std::isfinite(c.end()) ? c.end() : t0 + 1e6;
  std::optional<Conflict> first;
  for (const Reservation* e : near) {
    const double a = std::max(t0, e->begin());
    double b = std::min(t1, e->end());
    // Two holds that never end: one check at the later start suffices (neither moves).
    if (!std::isfinite(std::min(c.end(), e->end()))) b = std::min(b, std::max(a, std::max(c.trajectory.end_time(), e->trajectory.end_time())) + dt_);
    for (double t = a; t <= b + 1e-9; t += dt_) {
      if (first && t >= first->time) break;
      const auto mine = c.at(t);
      const auto theirs = e->at(t);
      bool hit = false;
      for (const auto& m : mine)
        for (const auto& o : theirs) hit = hit || layout::overlaps(layout::inflated(m, margin_), o);
      if (hit) {
        first = Conflict{e->job_id, e->label, t};
        break;
      }
    }
  }
  return first;
}

std::optional<Conflict> ReservationTable::commit(const std::vector<Reservation>& job) {
  for (const auto& r : job) {
    if (r.trajectory.empty()) throw std::invalid_argument("ReservationTable::commit: reservation '" + r.label + "' has no trajectory");
    if (auto c = first_conflict(r)) return c;
  }
  entries_.insert(entries_.end(), job.begin(), job.end());
  return std::nullopt;
}

std::size_t ReservationTable::release(const std::string& job_id) {
  const auto before = entries_.size();
  entries_.erase(std::remove_if(entries_.begin(), entries_.end(), [&](const Reservation& r) { return r.job_id == job_id; }),
                 entries_.end());
  return before - entries_.size();
}

}  // namespace icart::planner
