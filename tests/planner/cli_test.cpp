// icart-plan end to end: a real process on the demo garage, its JSON summary and its SVG.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

namespace {
std::string run(const std::string& cmd, int* status) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return out;
  char buf[4096];
  while (std::size_t n = fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  *status = pclose(p);
  return out;
}
std::string bin() {
  const char* b = std::getenv("ICART_BIN_DIR");
  return b ? b : "build/bin";
}
std::string src() {
  const char* d = std::getenv("ICART_SOURCE_DIR");
  return d ? d : ".";
}
}  // namespace

TEST(IcartPlan, ParkPrintsSummaryAndWritesSvg) {
  const std::string svg = testing::TempDir() + "icart_plan_test.svg";
  int status = -1;
  const std::string out =
      run(bin() + "/icart-plan --garage " + src() + "/garages/demo.json --park A05 --svg " + svg, &status);
  EXPECT_EQ(status, 0) << out;
  EXPECT_NE(out.find("\"status\": \"found\""), std::string::npos) << out;
  for (const char* key : {"\"length_m\"", "\"duration_s\"", "\"planning_ms\"", "\"collision_checks\"", "\"transport\""})
    EXPECT_NE(out.find(key), std::string::npos) << key;
  std::ifstream f(svg);
  std::stringstream ss;
  ss << f.rdbuf();
  EXPECT_NE(ss.str().find("<svg"), std::string::npos);
  EXPECT_NE(ss.str().find("<polyline"), std::string::npos);
  EXPECT_NE(ss.str().find("</svg>"), std::string::npos);
}

TEST(IcartPlan, RefusesUnknownSlotAndBadGarage) {
  int status = -1;
  run(bin() + "/icart-plan --garage " + src() + "/garages/demo.json --park Z99 2>&1", &status);
  EXPECT_NE(status, 0);
  const std::string bad = testing::TempDir() + "bad_garage.json";
  std::ofstream(bad) << "{\"format\": \"icart-garage/1\",\n \"name\": 3}\n";
  const std::string out = run(bin() + "/icart-plan --garage " + bad + " --park A01 2>&1", &status);
  EXPECT_NE(status, 0);
  EXPECT_NE(out.find("bad_garage.json:2: name: expected a non-empty string"), std::string::npos) << out;
}
