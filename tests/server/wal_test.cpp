// The store's WAL stays bounded while a real server takes a long run of job
// submissions (no pause in which a checkpoint could catch up by itself).
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>

#include "harness.hpp"
#include "icart/db/store.hpp"

using namespace icart::test;
using nlohmann::json;

namespace {
/// Sequential parks on one connection: each is a group commit of its own.
/// Without checkpoints each leaves ~39 KB in the WAL, so 1,000 of them would
/// leave ~39 MB, the limit crossed about ten times.
constexpr int kWalTestSubmissions = 1000;
/// One park's commit: its job row, event and car row with their indexes and
/// sequences, about 10 pages of 4 KiB (39 KB measured); 64 pages of 4 KiB with
/// their 24-byte frame headers leave room for b-tree splits.
constexpr std::int64_t kOneParkCommitBytes = 64 * (4096 + 24);
/// The store empties the WAL before the next write once a commit leaves it at
/// its limit or more, so it holds at most the limit plus the commit that crossed it.
constexpr std::int64_t kWalBoundBytes = icart::db::kWalLimitBytes + kOneParkCommitBytes;

std::int64_t wal_file_bytes(const fs::path& p) {
  std::error_code ec;
  const auto n = fs::file_size(p, ec);
  return ec ? 0 : static_cast<std::int64_t>(n);
}
}  // namespace

TEST(Wal, StaysUnderItsLimitPlusOneCommitThroughAThousandSubmissions) {
  TempDir dir;
  const std::string tok = make_token(dir.path / "garage.db", "operator");
  ServerProc srv(dir.path);
  const fs::path wal = srv.db().string() + "-wal";
  Conn c(srv.tcp());
  std::int64_t most = 0;
  for (int i = 0; i < kWalTestSubmissions; ++i) {
    const json req = {{"id", i},
                      {"token", tok},
                      {"method", "POST"},
                      {"path", "/api/v1/jobs"},
                      {"body", {{"kind", "park"}, {"plate", "WAL-" + std::to_string(i)},
                                {"car", {{"length_m", 4.2}, {"width_m", 1.8}}}, {"entry_bay", "IN1"}}}};
    ASSERT_TRUE(c.send_all(req.dump() + "\n"));
    ASSERT_TRUE(c.read_until([](const std::string& b) { return b.find('\n') != std::string::npos; }, 10s));
    const std::size_t nl = c.buffer().find('\n');
    const json r = json::parse(c.buffer().substr(0, nl));
    c.buffer().erase(0, nl + 1);
    ASSERT_EQ(r["status"], 201) << r.dump();
    most = std::max(most, wal_file_bytes(wal));
  }
  EXPECT_LE(most, kWalBoundBytes) << "the WAL grew to " << most << " bytes";
  EXPECT_GT(most, 0);
}
