// Token lifecycle against a real icart-server process: listing, revocation
// (through the route and through the CLI on the DB file while the server
// runs), expiry, and who may do what.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <iostream>

#include "harness.hpp"
#include "icart/api/crypto.hpp"

using namespace icart::test;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

// The requirement: a revoked token is refused within 1 s of its revocation,
// whether it was revoked through the API or by another process on the DB.
constexpr auto kRevocationBound = 1s;
// How long to keep asking before calling a token never refused: well past the
// bound, so that a failure says "never" and not merely "late".
constexpr auto kGiveUpAfter = 5s;
// A request with the token while waiting for its refusal, this often: a small
// fraction of the bound, so the poll adds little to what is measured.
constexpr auto kPollPeriod = 5ms;
// The longest lifetime a token may be given: 10 years of 365 days (auth.hpp).
constexpr std::int64_t kMaxLifetimeS = 10LL * 365 * 24 * 3600;

std::int64_t wall_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

/// Runs a shell command line; returns (exit code, stdout and stderr).
std::pair<int, std::string> sh(const std::string& cmd) { return run({"/bin/sh", "-c", cmd + " 2>&1"}); }

std::string token_cli(const std::string& args) { return server_bin() + " token " + args; }

class Tokens : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir;
    admin_ = make_token(db(), "admin");
    op_ = make_token(db(), "operator");
    viewer_ = make_token(db(), "viewer");
    srv_ = new ServerProc(dir_->path);
  }
  static void TearDownTestSuite() {
    delete srv_;
    delete dir_;
  }
  static fs::path db() { return dir_->path / "garage.db"; }
  static HttpResponse call(const std::string& method, const std::string& target, const std::string& token,
                           const std::string& body = "") {
    return http(srv_->http(), method, target, token, body);
  }
  static json list() {
    auto r = call("GET", "/api/v1/tokens", admin_);
    EXPECT_EQ(r.status, 200) << r.body;
    return json::parse(r.body)["tokens"];
  }
  /// A new token through the API: its id and the token.
  static std::pair<std::int64_t, std::string> issue(const std::string& body) {
    auto r = call("POST", "/api/v1/tokens", admin_, body);
    EXPECT_EQ(r.status, 201) << r.body;
    const auto j = json::parse(r.body);
    return {j["id"].get<std::int64_t>(), j["token"].get<std::string>()};
  }
  static std::int64_t id_of_label(const std::string& label) {
    for (const auto& t : list())
      if (t["label"] == label) return t["id"].get<std::int64_t>();
    ADD_FAILURE() << "no token labelled " << label;
    return 0;
  }
  /// Asks with the token until it is refused; the time from `revoked` to the
  /// first 401, or nothing if it was still accepted kGiveUpAfter later. Every
  /// answer before the 401 must be a 200.
  static std::optional<Clock::duration> time_to_refusal(const std::string& token, Clock::time_point revoked) {
    for (;;) {
      const auto r = call("GET", "/api/v1/robots", token);
      const auto now = Clock::now();
      if (r.status == 401) return now - revoked;
      EXPECT_EQ(r.status, 200) << r.body;
      if (now - revoked > kGiveUpAfter) return std::nullopt;
      std::this_thread::sleep_for(kPollPeriod);
    }
  }
  static void report(const char* how, Clock::duration d) {
    const auto ms = std::chrono::duration<double, std::milli>(d).count();
    std::cout << "[ revoked  ] " << how << ": refused " << ms << " ms after the revocation\n";
    ::testing::Test::RecordProperty("revoke_to_401_ms", std::to_string(ms));
  }
  static TempDir* dir_;
  static ServerProc* srv_;
  static std::string admin_, op_, viewer_;
};
TempDir* Tokens::dir_ = nullptr;
ServerProc* Tokens::srv_ = nullptr;
std::string Tokens::admin_, Tokens::op_, Tokens::viewer_;

TEST_F(Tokens, ListShowsEachTokensFieldsButNeverItsSecretOrHash) {
  const auto [id, tok] = issue(R"({"role":"operator","label":"kiosk-1"})");
  const auto r = call("GET", "/api/v1/tokens", admin_);
  ASSERT_EQ(r.status, 200) << r.body;
  const auto tokens = json::parse(r.body)["tokens"];
  ASSERT_GE(tokens.size(), 4u);
  const json* mine = nullptr;
  for (const auto& t : tokens) {
    EXPECT_EQ(t.size(), 6u) << t.dump();  // id, role, label, created_ms, expires_ms, expired
    if (t["id"] == id) mine = &t;
  }
  ASSERT_TRUE(mine);
  EXPECT_EQ((*mine)["role"], "operator");
  EXPECT_EQ((*mine)["label"], "kiosk-1");
  EXPECT_LE((*mine)["created_ms"].get<std::int64_t>(), wall_ms());
  EXPECT_TRUE((*mine)["expires_ms"].is_null());
  EXPECT_EQ((*mine)["expired"], false);
  auto [rc, out] = sh(token_cli("list --db " + db().string()));
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("kiosk-1"), std::string::npos) << out;
  EXPECT_NE(out.find("never"), std::string::npos) << out;
  for (const auto& secret : {admin_, op_, viewer_, tok}) {
    const auto hash = icart::api::sha256_hex(secret);
    for (const auto& shown : {r.body, out}) {
      EXPECT_EQ(shown.find(secret.substr(6)), std::string::npos);
      EXPECT_EQ(shown.find(hash), std::string::npos);
    }
  }
}

TEST_F(Tokens, OnlyAdminsListAndRevoke) {
  const auto [id, tok] = issue(R"({"role":"viewer","label":"kept"})");
  for (const auto& who : {op_, viewer_}) {
    EXPECT_EQ(call("GET", "/api/v1/tokens", who).status, 403);
    const auto r = call("DELETE", "/api/v1/tokens/" + std::to_string(id), who);
    EXPECT_EQ(r.status, 403);
    EXPECT_EQ(json::parse(r.body)["error"]["field"], "Authorization");
  }
  EXPECT_EQ(call("GET", "/api/v1/tokens", "").status, 401);
  EXPECT_EQ(call("DELETE", "/api/v1/tokens/" + std::to_string(id), "").status, 401);
  EXPECT_EQ(call("GET", "/api/v1/robots", tok).status, 200);  // the refused calls changed nothing
  EXPECT_EQ(id_of_label("kept"), id);
}

TEST_F(Tokens, AMalformedOrUnknownIdIsRefusedAndChangesNothing) {
  const std::size_t before = list().size();
  for (const std::string bad : {"abc", "0", "-1", "1.5", "%31", "99999999999999999999"}) {
    const auto r = call("DELETE", "/api/v1/tokens/" + bad, admin_);
    EXPECT_EQ(r.status, 400) << bad << ": " << r.body;
    EXPECT_EQ(json::parse(r.body)["error"]["field"], "id") << bad;
  }
  const auto r = call("DELETE", "/api/v1/tokens/987654", admin_);
  EXPECT_EQ(r.status, 404) << r.body;
  EXPECT_EQ(json::parse(r.body)["error"]["code"], "token_not_found");
  EXPECT_EQ(json::parse(r.body)["error"]["field"], "id");
  EXPECT_EQ(call("DELETE", "/api/v1/tokens/1?force=1", admin_).status, 400);
  EXPECT_EQ(call("POST", "/api/v1/tokens/1", admin_).status, 405);
  EXPECT_EQ(call("DELETE", "/api/v1/tokens", admin_).status, 405);
  EXPECT_EQ(list().size(), before);
  EXPECT_EQ(call("GET", "/api/v1/robots", admin_).status, 200);
}

TEST_F(Tokens, RevokedThroughTheRouteIsRefusedWithinOneSecond) {
  const auto [id, tok] = issue(R"({"role":"operator","label":"route"})");
  const auto [other_id, other] = issue(R"({"role":"operator","label":"route-other"})");
  ASSERT_EQ(call("GET", "/api/v1/robots", tok).status, 200);  // known to the server's cache
  const auto r = call("DELETE", "/api/v1/tokens/" + std::to_string(id), admin_);
  const auto revoked = Clock::now();
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(json::parse(r.body)["id"], id);
  EXPECT_EQ(json::parse(r.body)["label"], "route");
  const auto t = time_to_refusal(tok, revoked);
  ASSERT_TRUE(t) << "still accepted " << kGiveUpAfter.count() << " s after DELETE";
  report("DELETE /api/v1/tokens/{id}", *t);
  EXPECT_LT(*t, kRevocationBound);
  const auto refused = json::parse(call("GET", "/api/v1/robots", tok).body);
  const auto unknown = json::parse(call("GET", "/api/v1/robots", "icart_not_a_token").body);
  EXPECT_EQ(refused, unknown);  // a revoked token is told no more than an unknown one
  EXPECT_EQ(call("DELETE", "/api/v1/tokens/" + std::to_string(id), admin_).status, 404);
  EXPECT_EQ(call("GET", "/api/v1/robots", other).status, 200);  // only that token
  for (const auto& t2 : list()) EXPECT_NE(t2["id"], id);
  (void)other_id;
}

TEST_F(Tokens, RevokedThroughTheCliWhileTheServerRunsIsRefusedWithinOneSecond) {
  const std::string tok = make_token(db(), "viewer");
  const auto id = list().back()["id"].get<std::int64_t>();
  ASSERT_EQ(call("GET", "/api/v1/robots", tok).status, 200);  // known to the server's cache
  const auto started = Clock::now();
  auto [rc, out] = sh(token_cli("revoke " + std::to_string(id) + " --db " + db().string()));
  // The revocation is committed before the CLI exits: measured from its exit.
  const auto revoked = Clock::now();
  ASSERT_EQ(rc, 0) << out;
  const auto t = time_to_refusal(tok, revoked);
  ASSERT_TRUE(t) << "still accepted " << kGiveUpAfter.count() << " s after token revoke";
  report("icart-server token revoke (from its exit)", *t);
  report("icart-server token revoke (from its start)", *t + (revoked - started));
  EXPECT_LT(*t, kRevocationBound);
  EXPECT_EQ(call("GET", "/api/v1/robots", viewer_).status, 200);
}

// An admin may revoke the very token it uses (an admin can always make a new
// one with `icart-server token create` on the DB); the call itself succeeds.
TEST_F(Tokens, AnAdminMayRevokeTheTokenItIsUsing) {
  const auto [id, self] = issue(R"({"role":"admin","label":"self"})");
  const auto r = call("DELETE", "/api/v1/tokens/" + std::to_string(id), self);
  ASSERT_EQ(r.status, 200) << r.body;
  EXPECT_EQ(json::parse(r.body)["id"], id);
  EXPECT_EQ(call("GET", "/api/v1/tokens", self).status, 401);
}

TEST_F(Tokens, AnExpiredTokenIsRefusedLikeAnUnknownOne) {
  constexpr std::int64_t kShortLifetimeS = 1;  // the shortest a token may have
  constexpr std::int64_t kLongLifetimeS = 3600;
  auto [rc, out] = sh(token_cli("create --role viewer --label brief --expires-in " +
                                std::to_string(kShortLifetimeS) + " --db " + db().string()));
  ASSERT_EQ(rc, 0) << out;
  const std::string brief = out.substr(0, out.find('\n'));
  const auto [long_id, lasting] = issue(R"({"role":"viewer","label":"lasting","expires_in_s":3600})");
  std::optional<std::int64_t> brief_expiry;
  for (const auto& t : list()) {
    if (t["label"] == "brief") {
      brief_expiry = t["expires_ms"].get<std::int64_t>();
      EXPECT_EQ(t["expires_ms"], t["created_ms"].get<std::int64_t>() + kShortLifetimeS * 1000);
    }
    if (t["id"] == long_id) {
      EXPECT_EQ(t["expires_ms"], t["created_ms"].get<std::int64_t>() + kLongLifetimeS * 1000);
      EXPECT_EQ(t["expired"], false);
    }
  }
  ASSERT_TRUE(brief_expiry);
  // Refused once its time is up, never before; the wait is bounded only so
  // that a token never refused fails the test instead of hanging it.
  std::optional<HttpResponse> refused;
  const auto give_up = Clock::now() + kGiveUpAfter + std::chrono::seconds(kShortLifetimeS);
  while (!refused && Clock::now() < give_up) {
    auto r = call("GET", "/api/v1/robots", brief);
    if (r.status == 401) refused = r;
    else std::this_thread::sleep_for(kPollPeriod);
  }
  ASSERT_TRUE(refused) << "an expired token was still accepted";
  EXPECT_GE(wall_ms(), *brief_expiry);
  EXPECT_EQ(json::parse(refused->body), json::parse(call("GET", "/api/v1/robots", "icart_not_a_token").body));
  EXPECT_EQ(call("GET", "/api/v1/robots", lasting).status, 200);
  for (const auto& t : list()) {
    if (t["label"] == "brief") {
      EXPECT_EQ(t["expired"], true);
    }
  }
  std::tie(rc, out) = sh(token_cli("list --db " + db().string()));
  EXPECT_NE(out.find("(expired)"), std::string::npos) << out;
}

TEST_F(Tokens, ABadLifetimeIsRefusedAndCreatesNothing) {
  const std::size_t before = list().size();
  const std::vector<std::string> bad_json = {"0",    "-5", "1.5", "\"60\"", "null", std::to_string(kMaxLifetimeS + 1),
                                            "18446744073709551615"};
  for (const auto& bad : bad_json) {
    const auto r = call("POST", "/api/v1/tokens", admin_, R"({"role":"viewer","expires_in_s":)" + bad + "}");
    EXPECT_EQ(r.status, 400) << bad << ": " << r.body;
    EXPECT_EQ(json::parse(r.body)["error"]["field"], "expires_in_s") << bad;
  }
  const std::vector<std::string> bad_cli = {"0", "-5", std::to_string(kMaxLifetimeS + 1), "soon"};
  for (const auto& bad : bad_cli) {
    auto [rc, out] = sh(token_cli("create --role viewer --expires-in " + bad + " --db " + db().string()));
    EXPECT_NE(rc, 0) << bad << ": " << out;
    EXPECT_EQ(out.find("icart_"), std::string::npos) << out;
  }
  EXPECT_EQ(list().size(), before);
  const auto longest = call("POST", "/api/v1/tokens", admin_,
                            R"({"role":"viewer","expires_in_s":)" + std::to_string(kMaxLifetimeS) + "}");
  EXPECT_EQ(longest.status, 201) << longest.body;
}

TEST_F(Tokens, TheCliRefusesAnUnknownIdOrAMissingDatabaseAndChangesNothing) {
  const std::size_t before = list().size();
  auto [rc, out] = sh(token_cli("revoke 987654 --db " + db().string()));
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("no token with id 987654"), std::string::npos) << out;
  std::tie(rc, out) = sh(token_cli("revoke abc --db " + db().string()));
  EXPECT_NE(rc, 0) << out;
  const fs::path missing = dir_->path / "no-such.db";
  for (const std::string cmd : {"list --db ", "revoke 1 --db "}) {
    std::tie(rc, out) = sh(token_cli(cmd + missing.string()));
    EXPECT_NE(rc, 0) << cmd;
    EXPECT_NE(out.find("no database at"), std::string::npos) << out;
    EXPECT_FALSE(fs::exists(missing)) << cmd << " created a database";
  }
  EXPECT_EQ(list().size(), before);
}

}  // namespace
