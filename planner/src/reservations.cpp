#include "icart/planner/reservations.hpp"

#include <array>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "world.hpp"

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

using detail::Obb;

struct Aabb {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  void add(double x, double y, double r) {
    x0 = std::min(x0, x - r);
    y0 = std::min(y0, y - r);
    x1 = std::max(x1, x + r);
    y1 = std::max(y1, y + r);
  }
  void add(const Aabb& o) {
    x0 = std::min(x0, o.x0);
    y0 = std::min(y0, o.y0);
    x1 = std::max(x1, o.x1);
    y1 = std::max(y1, o.y1);
  }
  bool meets(const Aabb& o, double m) const { return x0 - m < o.x1 && o.x0 - m < x1 && y0 - m < o.y1 && o.y0 - m < y1; }
};

// Where a reservation can be during any time interval, from 1 s bins of its samples.
class Timeline {
 public:
  static constexpr double kBin = 1.0;
  explicit Timeline(const Reservation& r) : r_(r) {
    for (const auto& b : r.footprint) reach_ = std::max(reach_, std::hypot(b.pose.x, b.pose.y) + std::hypot(b.length, b.width) / 2);
    const auto& smp = r.trajectory.samples;
    ts_ = r.trajectory.start_time();
    te_ = r.trajectory.end_time();
    bins_.resize(static_cast<std::size_t>(std::floor((te_ - ts_) / kBin)) + 1);
    for (const auto& p : smp) {
      const auto k = std::min(bins_.size() - 1, static_cast<std::size_t>(std::max(0.0, (p.t - ts_) / kBin)));
      bins_[k].add(p.x, p.y, reach_);
      // A sample on a bin edge belongs to both neighbours' intervals.
      if (k > 0 && p.t - ts_ - static_cast<double>(k) * kBin < 1e-9) bins_[k - 1].add(p.x, p.y, reach_);
    }
    // Motion between samples stays within the neighbouring samples' reach grown by a step.
    for (auto& bb : bins_) {
      bb.x0 -= 0.5;
      bb.y0 -= 0.5;
      bb.x1 += 0.5;
      bb.y1 += 0.5;
    }
    start_.add(smp.front().x, smp.front().y, reach_);
    end_.add(smp.back().x, smp.back().y, reach_);
    for (const auto& bb : bins_) all_.add(bb);
  }
  double begin() const { return r_.begin(); }
  double end() const { return r_.end(); }
  const Aabb& all() const { return all_; }
  // Conservative extent over [ta, tb] (inside the reservation's life).
  Aabb over(double ta, double tb) const {
    Aabb a;
    if (ta <= ts_) a.add(start_);
    if (tb >= te_) a.add(end_);
    const double lo = std::max(ta, ts_), hi = std::min(tb, te_);
    if (lo <= hi) {
      const auto k0 = static_cast<std::size_t>(std::max(0.0, (lo - ts_) / kBin));
      const auto k1 = std::min(bins_.size() - 1, static_cast<std::size_t>(std::max(0.0, (hi - ts_) / kBin)));
      for (std::size_t k = k0; k <= k1 && k < bins_.size(); ++k) a.add(bins_[k]);
    }
    return a;
  }
  double motion_start() const { return ts_; }
  double motion_end() const { return te_; }
  // Footprint at t as fast boxes grown by margin (none while the reservation is absent);
  // returns how many.
  int at(double t, double margin, std::array<Obb, 3>& out) const {
    if (t < begin() || t > end()) return 0;
    return pose_at(t, margin, out);
  }
  // Footprint where the trajectory is at tau (its first / last pose outside its motion),
  // present or not.
  int pose_at(double tau, double margin, std::array<Obb, 3>& out) const {
    const auto s = layout::sample(r_.trajectory, tau);
    const double c = std::cos(s.pose.theta), sn = std::sin(s.pose.theta);
    int n = 0;
    for (const auto& b : r_.footprint) {
      if (n == 3) break;
      Obb& o = out[static_cast<std::size_t>(n++)];
      o.x = s.pose.x + c * b.pose.x - sn * b.pose.y;
      o.y = s.pose.y + sn * b.pose.x + c * b.pose.y;
      double cc = c, ss = sn;
      if (b.pose.theta != 0.0) {
        cc = std::cos(s.pose.theta + b.pose.theta);
        ss = std::sin(s.pose.theta + b.pose.theta);
      }
      o.c = cc;
      o.s = ss;
      o.hl = b.length / 2 + margin;
      o.hw = b.width / 2 + margin;
      o.ex = std::abs(cc) * o.hl + std::abs(ss) * o.hw;
      o.ey = std::abs(ss) * o.hl + std::abs(cc) * o.hw;
    }
    return n;
  }

 private:
  const Reservation& r_;
  double reach_ = 0, ts_ = 0, te_ = 0;
  std::vector<Aabb> bins_;
  Aabb start_, end_, all_;
};

}  // namespace

namespace {
bool any_overlap(const std::array<Obb, 3>& a, int na, const std::array<Obb, 3>& b, int nb) {
  for (int i = 0; i < na; ++i)
    for (int j = 0; j < nb; ++j)
      if (detail::overlap(a[static_cast<std::size_t>(i)], b[static_cast<std::size_t>(j)])) return true;
  return false;
}
}  // namespace

std::optional<Conflict> ReservationTable::first_conflict(const Reservation& c, const std::string& ignore_job,
                                                         double clearance) const {
  if (!(clearance >= 0) || !std::isfinite(clearance))
    throw std::invalid_argument("ReservationTable::first_conflict: time_clearance must be finite and >= 0");
  if (c.trajectory.empty()) return std::nullopt;
  const Timeline ct(c);
  const double c_start = c.trajectory.start_time();
  // The window [t - clearance, t + clearance] in check steps.
  const long J = static_cast<long>(std::ceil(clearance / dt_ - 1e-9));
  const long bin_steps = std::max(1L, std::lround(Timeline::kBin / dt_));
  std::optional<Conflict> first;
  std::array<Obb, 3> mine{}, theirs{}, their_last{};
  // Their footprint per window step of the current time bin, computed once.
  std::vector<std::array<Obb, 3>> cache;
  std::vector<signed char> cached_n;
  for (const auto& e : entries_) {
    if (!ignore_job.empty() && e.job_id == ignore_job) continue;
    if (e.trajectory.empty()) continue;
    // Moved later by up to the clearance, a finite hold ends up to that much later.
    const double e_gone = e.end() + clearance;
    if (e.begin() > c.end() || c.begin() > e_gone) continue;
    const Timeline et(e);
    if (!ct.all().meets(et.all(), margin_)) continue;  // the extents hold the holds too
    const double a = std::max(c.begin(), e.begin());
    double b = std::min(c.end(), e_gone);
    // Once both trajectories' ends (theirs moved by the clearance) are past, nothing moves:
    // one more check suffices.
    const double last_motion = std::max(c.trajectory.end_time(), e.trajectory.end_time() + clearance);
    b = std::min(b, std::max(a, last_motion) + dt_);
    const long kmax = static_cast<long>(std::floor((b - a) / dt_ + 1e-9));
    const double ets = et.motion_start(), ete = et.motion_end();
    long base = 0;  // cache index 0 is window step k0 - J of the current bin
    auto theirs_at = [&](long step, double tau) -> int {
      const auto idx = static_cast<std::size_t>(step - base);
      auto& n = cached_n[idx];
      if (n < 0) n = static_cast<signed char>(et.pose_at(tau, 0.0, cache[idx]));
      theirs = cache[idx];
      return n;
    };
    for (long k0 = 0; k0 <= kmax; k0 += bin_steps) {
      const double tb = a + static_cast<double>(k0) * dt_;
      if (first && tb >= first->time) break;
      const long k1 = std::min(kmax, k0 + bin_steps);
      const double tbe = a + static_cast<double>(k1) * dt_;
      if (!ct.over(tb, tbe).meets(et.over(tb - clearance, tbe + clearance), margin_)) continue;
      if (J > 0) {
        base = k0 - J;
        cache.resize(static_cast<std::size_t>(k1 - k0 + 2 * J + 1));
        cached_n.assign(cache.size(), -1);
      }
      bool hit = false;
      long k = k0;
      for (; k <= k1 && !hit; ++k) {
        const double t = a + static_cast<double>(k) * dt_;
        const int nm = ct.at(t, margin_, mine);
        if (nm == 0) continue;
        if (J == 0 || t <= c_start + 1e-9) {
          // Waiting at its first pose (or no clearance): the same instant only.
          hit = any_overlap(mine, nm, theirs, et.at(t, 0.0, theirs));
          continue;
        }
        // Their trajectory anywhere in the window, as long as they are there: moved by s,
        // they hold their last pose until hold_until + s, i.e. tau = t - s <= hold_until.
        bool done_first = false;
        for (long j = -J; j <= J && !hit; ++j) {
          const double tau = a + static_cast<double>(k + j) * dt_;
          if (tau > e.end() + 1e-9) break;
          if (tau <= ets) {  // their first pose: once
            if (done_first) continue;
            done_first = true;
          }
          hit = any_overlap(mine, nm, theirs, theirs_at(k + j, tau));
          if (tau >= ete) break;  // their last pose from here on
        }
      }
      if (hit) {
        const double t = a + static_cast<double>(k - 1) * dt_;
        if (!first || t < first->time) {
          // Delaying the candidate cannot help while it waits at its start (hold_from stays,
          // so it waits there in every later timing too), nor where it meets the last pose
          // of a reservation held for good when that one stands there for good from t on
          // (its motion over, moved by any s within the clearance) or it stays there for good
          // too: delayed, it comes there later, and they are still there.
          bool permanent = t <= c_start + 1e-9;
          const bool they_stay = !std::isfinite(e.end()) &&
                                 (t - clearance >= ete - 1e-9 || (t >= c.trajectory.end_time() && !std::isfinite(c.end())));
          if (!permanent && they_stay)
            permanent = any_overlap(mine, ct.at(t, margin_, mine), their_last, et.pose_at(ete, 0.0, their_last));
          first = Conflict{e.job_id, e.label, t, permanent};
        }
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
