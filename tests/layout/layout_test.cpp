// The garage format: the samples load, and every kind of malformed file is refused with
// a message that names the file, the field and the line.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "icart/layout/layout.hpp"

using namespace icart::layout;

namespace {

std::string source_dir() {
  const char* d = std::getenv("ICART_SOURCE_DIR");
  return d ? d : ".";
}

std::string demo_text() {
  std::ifstream in(source_dir() + "/garages/demo.json");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int line_of(const std::string& text, const std::string& needle) {
  const auto p = text.find(needle);
  if (p == std::string::npos) return -1;
  int line = 1;
  for (std::size_t k = 0; k < p; ++k) line += text[k] == '\n';
  return line;
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto p = text.find(from);
  EXPECT_NE(p, std::string::npos) << from;
  if (p != std::string::npos) text.replace(p, from.size(), to);
  return text;
}

// Parses text that must be refused; returns the error.
LayoutError refused(const std::string& text) {
  try {
    parse_layout(text, "bad.json");
  } catch (const LayoutError& e) {
    return e;
  }
  ADD_FAILURE() << "the layout was accepted";
  return LayoutError("bad.json", {});
}

bool mentions(const LayoutError& e, const std::string& field, const std::string& words, int line = -1) {
  for (const auto& is : e.issues())
    if (is.field == field && is.message.find(words) != std::string::npos && (line < 0 || is.line == line)) return true;
  return false;
}

}  // namespace

TEST(Layout, DemoLoads) {
  const Layout L = load_layout(source_dir() + "/garages/demo.json");
  EXPECT_EQ(L.name, "demo");
  EXPECT_GE(L.slots.size(), 18u);
  EXPECT_LE(L.slots.size(), 24u);
  EXPECT_EQ(L.pairs.size(), 2u);
  EXPECT_DOUBLE_EQ(L.robot.length, 2.3);
  EXPECT_DOUBLE_EQ(L.robot.width, 1.0);
  EXPECT_NEAR(L.slots[0].pose.theta, M_PI / 2, 1e-12);
  EXPECT_NO_THROW(L.home_of("R1"));
  EXPECT_THROW(L.home_of("nobody"), std::out_of_range);
}

TEST(Layout, LargeLoads) {
  const Layout L = load_layout(source_dir() + "/garages/large.json");
  EXPECT_GE(L.slots.size(), 200u);
  EXPECT_GE(L.pairs.size(), 6u);
  EXPECT_GE(L.pillars.size(), 20u);
}

TEST(Layout, MissingFileIsRefused) {
  try {
    load_layout("/nonexistent/garage.json");
    FAIL();
  } catch (const LayoutError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/garage.json: cannot open file"), std::string::npos);
  }
}

TEST(Layout, SyntaxErrorNamesTheLine) {
  const std::string t = replaced(demo_text(), "\"name\": \"demo\",", "\"name\": \"demo\" oops");
  const auto e = refused(t);
  ASSERT_EQ(e.issues().size(), 1u);
  EXPECT_EQ(e.issues()[0].line, line_of(t, "oops"));
  EXPECT_NE(std::string(e.what()).find("bad.json:" + std::to_string(line_of(t, "oops")) + ": invalid JSON"), std::string::npos)
      << e.what();
}

TEST(Layout, WrongTypeNamesFieldAndLine) {
  const std::string t = replaced(demo_text(), "{\"x\": 15.1,", "{\"x\": \"15.1\",");
  const auto e = refused(t);
  EXPECT_TRUE(mentions(e, "slots[1].pose.x", "expected a number", line_of(t, "\"15.1\""))) << e.what();
  EXPECT_NE(std::string(e.what()).find("bad.json:" + std::to_string(line_of(t, "\"15.1\"")) + ": slots[1].pose.x"),
            std::string::npos)
      << e.what();
}

TEST(Layout, MissingFieldIsRefused) {
  const std::string t = replaced(demo_text(), "\"max_car\"", "\"max_cars\"");
  const auto e = refused(t);
  EXPECT_TRUE(mentions(e, "max_cars", "unknown field")) << e.what();
}

TEST(Layout, UnsupportedFormatIsRefused) {
  const auto e = refused(replaced(demo_text(), "icart-garage/1", "icart-garage/9"));
  EXPECT_TRUE(mentions(e, "format", "unsupported format", 2)) << e.what();
}

TEST(Layout, NonPositiveSizeIsRefused) {
  const auto e = refused(replaced(demo_text(), "\"width\": 1.0,", "\"width\": -1.0,"));
  EXPECT_TRUE(mentions(e, "robot.width", "must be > 0")) << e.what();
}

TEST(Layout, DuplicateSlotIdIsRefused) {
  const std::string t = replaced(demo_text(), "\"id\": \"A02\"", "\"id\": \"A01\"");
  const auto e = refused(t);
  EXPECT_TRUE(mentions(e, "slots[1].id", "duplicate id 'A01'", line_of(t, "{\"id\": \"A01\", \"pose\": {\"x\": 15.1"))) << e.what();
}

TEST(Layout, UnknownHomeIsRefused) {
  const auto e = refused(replaced(demo_text(), "{\"id\": \"R2\", \"home\": \"H2\"}", "{\"id\": \"R2\", \"home\": \"H9\"}"));
  EXPECT_TRUE(mentions(e, "robots[1].home", "unknown home 'H9'")) << e.what();
}

TEST(Layout, SlotSmallerThanCarIsRefused) {
  const auto e = refused(replaced(demo_text(), "\"heading_deg\": 90}, \"size\": [5.3, 2.0]", "\"heading_deg\": 90}, \"size\": [4.3, 2.0]"));
  EXPECT_TRUE(mentions(e, "slots[0].size", "slot A01: smaller than the largest car")) << e.what();
}

TEST(Layout, PillarInRobotGapIsRefused) {
  // A pillar in the gap between A01 (x 11.7) and A02 (x 15.1), level with the cars' middles.
  const auto e = refused(replaced(demo_text(), "\"pillars\": [],", "\"pillars\": [{\"center\": [13.4, 2.75], \"size\": [0.4, 0.4]}],"));
  EXPECT_TRUE(mentions(e, "slots[0].pose", "slot A01: the robot gap on its right side")) << e.what();
  EXPECT_TRUE(mentions(e, "slots[1].pose", "slot A02: the robot gap on its left side")) << e.what();
  EXPECT_NE(std::string(e.what()).find("blocked by pillars[0]"), std::string::npos);
}

TEST(Layout, SlotsTooCloseLeaveNoRobotGap) {
  // A02 moved 0.6 m towards A01: the gap between the cars is 0.9 m, less than a robot.
  const auto e = refused(replaced(demo_text(), "{\"x\": 15.1,", "{\"x\": 14.5,"));
  EXPECT_TRUE(mentions(e, "slots[0].pose", "blocked by slot A02")) << e.what();
}

TEST(Layout, NarrowAisleIsRefused) {
  // Row B moved 2.5 m into the 7 m aisle: the carried assembly (5 x 4 m) cannot turn.
  std::string t = demo_text();
  for (std::size_t p; (p = t.find("\"y\": 15.05")) != std::string::npos;) t.replace(p, 10, "\"y\": 12.55");
  const auto e = refused(t);
  EXPECT_TRUE(mentions(e, "slots[0].pose", "carried assembly")) << e.what();
}

TEST(Layout, HomeInAisleBlockingGapIsRefused) {
  const auto e = refused(replaced(demo_text(), "{\"id\": \"H1\", \"pose\": {\"x\": 0.9, \"y\": 1.3,", "{\"id\": \"H1\", \"pose\": {\"x\": 13.4, \"y\": 4.0,"));
  EXPECT_TRUE(mentions(e, "homes[0].pose", "blocks the robot gap of slot A01")) << e.what();
}

TEST(Layout, ValidatorReportsEveryIssue) {
  const auto e = refused(replaced(replaced(demo_text(), "\"id\": \"A02\"", "\"id\": \"A01\""), "{\"x\": 18.5,", "{\"x\": 17.9,"));
  EXPECT_GE(e.issues().size(), 2u);
}

TEST(Layout, FootprintHelpers) {
  const Layout L = load_layout(source_dir() + "/garages/demo.json");
  EXPECT_DOUBLE_EQ(L.robot.dock_gap, 0.1);
  EXPECT_DOUBLE_EQ(dock_offset(L.robot, L.max_car), 0.95 + 0.1 + 0.5);
  const Box a = assembly_box(L.robot, L.max_car, {1, 2, 0.5});
  EXPECT_DOUBLE_EQ(a.length, 5.0);
  EXPECT_DOUBLE_EQ(a.width, 1.9 + 2 * (0.1 + 1.0));
  EXPECT_DOUBLE_EQ(a.pose.theta, 0.5);
}

TEST(Layout, MutatedFilesAreAcceptedOrRefusedCleanly) {
  // Random single edits of the demo file: each is either a valid garage or a LayoutError
  // with at least one issue; nothing else escapes (no crash, no other exception).
  const std::string base = demo_text();
  std::uint32_t seed = 12345;
  auto rnd = [&](std::size_t n) {
    seed = seed * 1664525u + 1013904223u;
    return static_cast<std::size_t>(seed >> 8) % n;
  };
  const char* junk[] = {"", "0", "-1", "\"x\"", "{", "]", ",", "1e999", "null", "[1,2]", "{}", "3.5"};
  int refused_count = 0;
  for (int i = 0; i < 400; ++i) {
    std::string t = base;
    const std::size_t at = rnd(t.size());
    t.replace(at, rnd(6), junk[rnd(sizeof junk / sizeof *junk)]);
    try {
      parse_layout(t, "mutant.json");
    } catch (const LayoutError& e) {
      ++refused_count;
      EXPECT_FALSE(e.issues().empty());
      EXPECT_NE(std::string(e.what()).find("mutant.json"), std::string::npos);
    } catch (const std::exception& e) {
      ADD_FAILURE() << "unexpected exception: " << e.what() << " for edit at " << at;
    }
  }
  EXPECT_GT(refused_count, 300);
}
