#include "icart/layout/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <nlohmann/json.hpp>

namespace icart::layout {

Trapezoid::Trapezoid(double distance_m, double v, double acc)
    : distance(distance_m), a(acc), ta(std::min(v / acc, std::sqrt(distance_m / acc))) {
  v_peak = a * ta;
  tc = v_peak > 0 ? (distance - a * ta * ta) / v_peak : 0.0;
  T = 2 * ta + tc;
}

void Trapezoid::at(double t, double& s, double& speed) const {
  const double tt = std::clamp(t, 0.0, T);
  if (tt < ta) {
    s = 0.5 * a * tt * tt;
    speed = a * tt;
  } else if (tt < ta + tc) {
    s = 0.5 * a * ta * ta + v_peak * (tt - ta);
    speed = v_peak;
  } else {
    const double td = T - tt;
    s = distance - 0.5 * a * td * td;
    speed = a * td;
  }
}

double Trajectory::length() const {
  double L = 0;
  for (std::size_t k = 1; k < samples.size(); ++k)
    L += std::hypot(samples[k].x - samples[k - 1].x, samples[k].y - samples[k - 1].y);
  return L;
}

TrajectoryState sample(const Trajectory& tr, double t) {
  TrajectoryState s;
  if (tr.samples.empty()) return s;
  const auto& f = tr.samples.front();
  const auto& b = tr.samples.back();
  if (t <= f.t || tr.samples.size() == 1) {
    s.pose = {f.x, f.y, f.theta};
    return s;
  }
  if (t >= b.t) {
    s.pose = {b.x, b.y, b.theta};
    return s;
  }
  std::size_t k = static_cast<std::size_t>((t - f.t) / tr.dt);
  k = std::min(k, tr.samples.size() - 2);
  while (k > 0 && tr.samples[k].t > t) --k;
  while (k + 2 < tr.samples.size() && tr.samples[k + 1].t < t) ++k;
  const auto& p = tr.samples[k];
  const auto& q = tr.samples[k + 1];
  const double h = q.t - p.t;
  const double u = h > 0 ? (t - p.t) / h : 0.0;
  // Hermite basis and derivatives.
  const double h00 = 2 * u * u * u - 3 * u * u + 1, h10 = u * u * u - 2 * u * u + u;
  const double h01 = -2 * u * u * u + 3 * u * u, h11 = u * u * u - u * u;
  const double d00 = (6 * u * u - 6 * u) / h, d10 = 3 * u * u - 4 * u + 1;
  const double d01 = (-6 * u * u + 6 * u) / h, d11 = 3 * u * u - 2 * u;
  auto pos = [&](double a, double va, double bb, double vb) { return h00 * a + h10 * h * va + h01 * bb + h11 * h * vb; };
  auto vel = [&](double a, double va, double bb, double vb) { return d00 * a + d10 * va + d01 * bb + d11 * vb; };
  s.pose = {pos(p.x, p.vx, q.x, q.vx), pos(p.y, p.vy, q.y, q.vy), pos(p.theta, p.omega, q.theta, q.omega)};
  s.vx = vel(p.x, p.vx, q.x, q.vx);
  s.vy = vel(p.y, p.vy, q.y, q.vy);
  s.omega = vel(p.theta, p.omega, q.theta, q.omega);
  s.ax = p.ax + u * (q.ax - p.ax);
  s.ay = p.ay + u * (q.ay - p.ay);
  s.alpha = p.alpha + u * (q.alpha - p.alpha);
  return s;
}

Trajectory shifted(const Trajectory& tr, double delay) {
  Trajectory out = tr;
  for (auto& s : out.samples) s.t += delay;
  return out;
}

std::string to_json(const Trajectory& tr) {
  nlohmann::json j;
  j["dt"] = tr.dt;
  auto& arr = j["samples"] = nlohmann::json::array();
  for (const auto& s : tr.samples) arr.push_back({s.t, s.x, s.y, s.theta, s.vx, s.vy, s.omega, s.ax, s.ay, s.alpha});
  return j.dump();
}

Trajectory trajectory_from_json(std::string_view text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text.begin(), text.end());
  } catch (const nlohmann::json::exception& e) {  // parse_error, or out_of_range for 1e999
    throw std::invalid_argument(std::string("trajectory: invalid JSON: ") + e.what());
  }
  if (!j.is_object() || !j.contains("dt") || !j["dt"].is_number() || !j.contains("samples") || !j["samples"].is_array())
    throw std::invalid_argument("trajectory: expected {\"dt\": number, \"samples\": [...]}");
  Trajectory tr;
  tr.dt = j["dt"].get<double>();
  if (!(tr.dt > 0) || !std::isfinite(tr.dt)) throw std::invalid_argument("trajectory: dt must be > 0");
  for (std::size_t k = 0; k < j["samples"].size(); ++k) {
    const auto& a = j["samples"][k];
    if (!a.is_array() || a.size() != 10)
      throw std::invalid_argument("trajectory: samples[" + std::to_string(k) + "] must hold 10 numbers");
    double v[10];
    for (std::size_t i = 0; i < 10; ++i) {
      if (!a[i].is_number() || !std::isfinite(a[i].get<double>()))
        throw std::invalid_argument("trajectory: samples[" + std::to_string(k) + "][" + std::to_string(i) + "] is not a finite number");
      v[i] = a[i].get<double>();
    }
    if (!tr.samples.empty() && std::abs(v[0] - tr.samples.back().t - tr.dt) > 1e-6 * std::max(1.0, std::abs(v[0])))
      throw std::invalid_argument("trajectory: samples[" + std::to_string(k) + "] time does not advance by dt");
    tr.samples.push_back({v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9]});
  }
  return tr;
}

}  // namespace icart::layout
