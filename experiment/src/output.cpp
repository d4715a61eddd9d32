// CSV and SVG output of the experiment.
#include "icart/experiment/experiment.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <sstream>
#include <stdexcept>

namespace icart::experiment {

void writeCsv(const std::string& path, const std::vector<LogRow>& log) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error("cannot write " + path);
  out << "t,xd_x,xd_y,xd_theta,xef_x,xef_y,xef_theta,x_x,x_y,x_theta,"
         "fl_x,fl_y,fl_m,ff_x,ff_y,ff_m,dxfr_x,dxfr_y,dxfr_theta\n";
  char buf[512];
  for (const auto& r : log) {
    std::snprintf(buf, sizeof buf,
                  "%.3f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f,%.6f,%.6f,%.6f\n",
                  r.t, r.x_d.x(), r.x_d.y(), r.x_d.z(), r.x_ef.x(), r.x_ef.y(), r.x_ef.z(), r.x.x(), r.x.y(), r.x.z(),
                  r.f_l.x(), r.f_l.y(), r.f_l.z(), r.f_f.x(), r.f_f.y(), r.f_f.z(), r.dx_fr.x(), r.dx_fr.y(),
                  r.dx_fr.z());
    out << buf;
  }
}

namespace {

struct Series {
  std::string label;
  std::string colour;
  std::string dash;  // SVG stroke-dasharray, empty = solid
  std::function<double(const LogRow&)> value;
};

double niceStep(double range) {
  const double raw = range / 5.0;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (raw <= m * p) return m * p;
  return 10.0 * p;
}

void panel(std::ostringstream& svg, const std::vector<LogRow>& log, double x0, double y0, double w, double h,
           const std::string& title, const std::string& unit, const std::vector<Series>& series) {
  double lo = 1e300, hi = -1e300;
  for (const auto& s : series)
    for (const auto& r : log) {
      const double v = s.value(r);
      if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
    }
  if (!(hi > lo)) lo -= 1.0, hi += 1.0;
  const double pad = 0.05 * (hi - lo);
  lo -= pad, hi += pad;
  const double t0 = log.front().t, t1 = std::max(log.back().t, t0 + 1e-9);
  const double px = x0 + 70, pw = w - 85, py = y0 + 25, ph = h - 55;
  auto X = [&](double t) { return px + (t - t0) / (t1 - t0) * pw; };
  auto Y = [&](double v) { return py + ph - (v - lo) / (hi - lo) * ph; };
  svg << "<g font-family='sans-serif' font-size='11'>\n";
  svg << "<text x='" << px << "' y='" << y0 + 15 << "' font-size='13' font-weight='bold'>" << title << "</text>\n";
  svg << "<rect x='" << px << "' y='" << py << "' width='" << pw << "' height='" << ph
      << "' fill='none' stroke='#444'/>\n";
  // Ticks at integer multiples of a nice step, labelled without rounding noise.
  auto label = [](double v, double step) {
    char b[32];
    std::snprintf(b, sizeof b, "%g", std::abs(v) < 1e-9 * step ? 0.0 : v);
    return std::string(b);
  };
  const double ys = niceStep(hi - lo);
  for (long k = static_cast<long>(std::ceil(lo / ys)); static_cast<double>(k) * ys <= hi; ++k) {
    const double v = static_cast<double>(k) * ys;
    svg << "<line x1='" << px << "' x2='" << px + pw << "' y1='" << Y(v) << "' y2='" << Y(v)
        << "' stroke='#ddd'/><text x='" << px - 5 << "' y='" << Y(v) + 4 << "' text-anchor='end'>" << label(v, ys)
        << "</text>\n";
  }
  const double ts = niceStep(t1 - t0);
  for (long k = static_cast<long>(std::ceil(t0 / ts)); static_cast<double>(k) * ts <= t1 + 1e-9; ++k) {
    const double t = static_cast<double>(k) * ts;
    svg << "<text x='" << X(t) << "' y='" << py + ph + 14 << "' text-anchor='middle'>" << label(t, ts) << "</text>\n";
  }
  svg << "<text x='" << px + pw / 2 << "' y='" << py + ph + 28 << "' text-anchor='middle'>time [s]</text>\n";
  svg << "<text transform='translate(" << x0 + 12 << "," << py + ph / 2 << ") rotate(-90)' text-anchor='middle'>"
      << unit << "</text>\n";
  double lx = px + 8;
  for (const auto& s : series) {
    svg << "<polyline fill='none' stroke='" << s.colour << "' stroke-width='1.4'"
        << (s.dash.empty() ? "" : " stroke-dasharray='" + s.dash + "'") << " points='";
    const std::size_t stride = std::max<std::size_t>(1, log.size() / 1500);
    for (std::size_t i = 0; i < log.size(); i += stride) {
      const double v = s.value(log[i]);
      if (std::isfinite(v)) svg << X(log[i].t) << ',' << Y(v) << ' ';
    }
    svg << "'/>\n";
    svg << "<line x1='" << lx << "' x2='" << lx + 18 << "' y1='" << py + 10 << "' y2='" << py + 10 << "' stroke='"
        << s.colour << "' stroke-width='2'" << (s.dash.empty() ? "" : " stroke-dasharray='" + s.dash + "'")
        << "/><text x='" << lx + 22 << "' y='" << py + 14 << "'>" << s.label << "</text>\n";
    lx += 30 + 6.5 * static_cast<double>(s.label.size());
  }
  svg << "</g>\n";
}

}  // namespace

void writeSvg(const std::string& path, const std::vector<LogRow>& log, const std::string& title) {
  if (log.empty()) throw std::runtime_error("nothing to plot");
  const double W = 1100, H = 900, pw = W / 2, ph = (H - 40) / 3;
  std::ostringstream svg;
  svg << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H << "' viewBox='0 0 " << W << ' '
      << H << "'>\n<rect width='100%' height='100%' fill='white'/>\n";
  svg << "<text x='" << W / 2 << "' y='24' text-anchor='middle' font-family='sans-serif' font-size='16'>" << title
      << "</text>\n";
  const char* names[3] = {"x", "y", "theta"};
  const char* units[3] = {"[m]", "[m]", "[rad]"};
  const char* fnames[3] = {"force x", "force y", "moment z"};
  const char* funits[3] = {"[N]", "[N]", "[N m]"};
  const char* letters = "abcdef";
  for (int a = 0; a < 3; ++a) {
    const int i = a;
    std::vector<Series> traj = {
        {"leader reference", "#1f77b4", "", [i](const LogRow& r) { return r.x_d(i); }},
        {"follower estimate", "#d62728", "6,4", [i](const LogRow& r) { return r.x_ef(i); }},
        {"actual", "#2ca02c", "2,2", [i](const LogRow& r) { return r.x(i); }},
    };
    panel(svg, log, 0, 40 + a * ph, pw, ph, std::string("(") + letters[2 * a] + ") " + names[a], units[a], traj);
    std::vector<Series> force = {
        {"leader", "#1f77b4", "", [i](const LogRow& r) { return r.f_l(i); }},
        {"follower", "#d62728", "6,4", [i](const LogRow& r) { return r.f_f(i); }},
    };
    panel(svg, log, pw, 40 + a * ph, pw, ph, std::string("(") + letters[2 * a + 1] + ") " + fnames[a], funits[a],
          force);
  }
  svg << "</svg>\n";
  std::ofstream out(path);
  if (!out) throw std::runtime_error("cannot write " + path);
  out << svg.str();
}

}  // namespace icart::experiment
