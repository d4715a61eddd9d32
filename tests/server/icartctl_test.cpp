// icartctl against a real server: submit, list, show, cancel, slots, robots,
// and its exit codes.
#include <gtest/gtest.h>

#include "harness.hpp"

using namespace icart::test;

namespace {
std::string ctl() { return (bin_dir() / "icartctl").string(); }
}

TEST(Icartctl, SubmitListShowCancelSlotsRobots) {
  TempDir dir;
  const std::string tok = make_token(dir.path / "garage.db", "operator");
  ServerProc srv(dir.path);
  const std::string url = "http://127.0.0.1:" + std::to_string(srv.http());
  auto c = [&](std::vector<std::string> args) {
    std::vector<std::string> all = {ctl(), "--server", url, "--token", tok};
    all.insert(all.end(), args.begin(), args.end());
    return run(all);
  };
  auto [rc, out] = c({"submit", "park", "--plate", "CTL-1", "--length", "4.4", "--width", "1.8", "--bay", "IN1"});
  EXPECT_EQ(rc, 0);
  EXPECT_NE(out.find("CTL-1"), std::string::npos);
  EXPECT_NE(out.find("queued"), std::string::npos);
  // Refused by the server: exit code 1.
  EXPECT_EQ(c({"submit", "park", "--plate", "CTL-1", "--length", "4.4", "--width", "1.8", "--bay", "IN1"}).first, 1);
  EXPECT_EQ(c({"submit", "park", "--plate", "CTL-2", "--length", "4.4", "--width", "1.8", "--bay", "NOPE"}).first, 1);
  // A declared mass is sent and shown; an overweight car is refused.
  auto heavy = c({"submit", "park", "--plate", "CTL-3", "--length", "5", "--width", "1.9", "--mass", "2300", "--bay", "IN1"});
  EXPECT_EQ(heavy.first, 0);
  EXPECT_NE(heavy.second.find("2300 kg"), std::string::npos) << heavy.second;
  auto over = c({"submit", "park", "--plate", "CTL-4", "--length", "5", "--width", "1.9", "--mass", "2900", "--bay", "IN1"});
  EXPECT_EQ(over.first, 1);
  auto list = c({"list"});
  EXPECT_EQ(list.first, 0);
  EXPECT_NE(list.second.find("CTL-1"), std::string::npos);
  auto show = c({"show", "1"});
  EXPECT_EQ(show.first, 0);
  EXPECT_NE(show.second.find("-> queued"), std::string::npos);
  auto json_out = c({"--json", "show", "1"});
  EXPECT_NE(json_out.second.find("\"events\""), std::string::npos);
  auto cancel = c({"cancel", "1"});
  EXPECT_EQ(cancel.first, 0);
  EXPECT_NE(cancel.second.find("cancelled"), std::string::npos);
  // watch of a finished job returns at once: 1 because it did not end done.
  EXPECT_EQ(c({"watch", "1"}).first, 1);
  auto slots = c({"slots"});
  EXPECT_EQ(slots.first, 0);
  EXPECT_NE(slots.second.find("A01"), std::string::npos);
  auto robots = c({"robots"});
  EXPECT_EQ(robots.first, 0);
  EXPECT_NE(robots.second.find("R1"), std::string::npos);
  // No token: the server's 401 is reported, exit code 1.
  EXPECT_EQ(run({ctl(), "--server", url, "list"}).first, 1);
}

TEST(Icartctl, UnreachableServerIsExitCode2) {
  EXPECT_EQ(run({ctl(), "--server", "http://127.0.0.1:1", "--token", "x", "list"}).first, 2);
}
