#include "svg.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace icart::demo {

namespace {

// World y points north; SVG y points down: flip about the outline.
struct View {
  double x0, y1, scale;
  double X(double x) const { return (x - x0) * scale; }
  double Y(double y) const { return (y1 - y) * scale; }
};

void box(std::ostringstream& o, const View& v, double cx, double cy, double th, double len, double wid,
         const char* fill, const char* stroke, double opacity = 1.0) {
  const double c = std::cos(th), s = std::sin(th);
  const double hx = len / 2, hy = wid / 2;
  const double px[4] = {hx, -hx, -hx, hx}, py[4] = {hy, hy, -hy, -hy};
  o << "<polygon points=\"";
  for (int i = 0; i < 4; ++i) {
    const double x = cx + c * px[i] - s * py[i], y = cy + s * px[i] + c * py[i];
    char b[64];
    std::snprintf(b, sizeof b, "%.2f,%.2f ", v.X(x), v.Y(y));
    o << b;
  }
  o << "\" fill=\"" << fill << "\" stroke=\"" << stroke << "\" stroke-width=\"1\" fill-opacity=\"" << opacity << "\"/>\n";
}

void text(std::ostringstream& o, double x, double y, double size, const std::string& t, const char* anchor = "middle") {
  char b[96];
  std::snprintf(b, sizeof b, "<text x=\"%.1f\" y=\"%.1f\" font-size=\"%.1f\" text-anchor=\"%s\" ", x, y, size, anchor);
  o << b << "font-family=\"sans-serif\">" << t << "</text>\n";
}

}  // namespace

std::string garage_svg(const layout::Layout& L, const launch::SimStatus& sim,
                       const std::map<std::string, std::string>& slot_state,
                       const std::map<std::string, CarSize>& car_sizes, const std::string& caption) {
  const double W = L.outline_max.x - L.outline_min.x, H = L.outline_max.y - L.outline_min.y;
  const double scale = std::min(1400.0 / W, 900.0 / H);
  const View v{L.outline_min.x, L.outline_max.y, scale};
  const double pw = W * scale, ph = H * scale;
  std::ostringstream o;
  char hdr[256];
  std::snprintf(hdr, sizeof hdr,
                "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.0f\" height=\"%.0f\" viewBox=\"-10 -10 %.0f %.0f\">\n",
                pw + 20, ph + 60, pw + 20, ph + 60);
  o << hdr;
  o << "<rect x=\"-10\" y=\"-10\" width=\"" << pw + 20 << "\" height=\"" << ph + 60 << "\" fill=\"white\"/>\n";
  o << "<rect x=\"0\" y=\"0\" width=\"" << pw << "\" height=\"" << ph
    << "\" fill=\"#f4f4f0\" stroke=\"#333\" stroke-width=\"" << std::max(2.0, L.wall_thickness * scale) << "\"/>\n";
  for (const auto& z : L.no_go) box(o, v, z.pose.x, z.pose.y, z.pose.theta, z.length, z.width, "#f3c6c6", "#c66");
  for (const auto& w : L.walls) box(o, v, w.pose.x, w.pose.y, w.pose.theta, w.length, w.width, "#555", "#333");
  for (const auto& p : L.pillars) box(o, v, p.pose.x, p.pose.y, p.pose.theta, p.length, p.width, "#777", "#333");
  const double fs = std::max(6.0, 0.55 * scale);
  for (const auto& s : L.slots) {
    auto it = slot_state.find(s.id);
    const std::string st = it == slot_state.end() ? "free" : it->second;
    const char* fill = st == "occupied" ? "#dfe8f7" : st == "reserved" ? "#fbefc4" : "#ffffff";
    box(o, v, s.pose.x, s.pose.y, s.pose.theta, s.length, s.width, fill, "#99a");
    text(o, v.X(s.pose.x), v.Y(s.pose.y) + fs / 3, fs, s.id);
  }
  for (const auto& b : L.bays) {
    const bool entry = b.kind == layout::Bay::Kind::Entry;
    box(o, v, b.pose.x, b.pose.y, b.pose.theta, b.length, b.width, entry ? "#d6f0d6" : "#f0dcd6", entry ? "#393" : "#933");
    text(o, v.X(b.pose.x), v.Y(b.pose.y - b.length / 2) + fs * 1.2, fs * 1.2, b.id);
  }
  for (const auto& h : L.homes) box(o, v, h.pose.x, h.pose.y, h.pose.theta, L.robot.length, L.robot.width, "none", "#bbb");
  for (const auto& c : sim.cars) {
    CarSize sz;
    if (auto it = car_sizes.find(c.id); it != car_sizes.end()) sz = it->second;
    box(o, v, c.x, c.y, c.theta, sz.length, sz.width, c.carried ? "#e8833a" : "#3a6fe8", "#223", 0.85);
    text(o, v.X(c.x), v.Y(c.y) + fs / 3, fs, c.id);
  }
  static const char* pair_colours[] = {"#2a9d8f", "#8e44ad", "#d35400", "#27ae60", "#c0392b", "#2c3e50"};
  for (std::size_t i = 0; i < sim.robots.size(); ++i) {
    const auto& r = sim.robots[i];
    int pair = 0;
    for (std::size_t p = 0; p < L.pairs.size(); ++p)
      if (L.pairs[p].robots[0] == r.id || L.pairs[p].robots[1] == r.id) pair = static_cast<int>(p);
    box(o, v, r.x, r.y, r.theta, L.robot.length, L.robot.width, r.connected ? pair_colours[pair % 6] : "#aaa", "#111",
        r.lifted ? 1.0 : 0.7);
    text(o, v.X(r.x), v.Y(r.y) + fs / 3, fs * 0.9, r.id);
  }
  text(o, 0, ph + 30, 16, caption, "start");
  o << "</svg>\n";
  return o.str();
}

void write_file_atomic(const std::string& path, const std::string& t) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    f << t;
  }
  std::filesystem::rename(tmp, path);
}

}  // namespace icart::demo
