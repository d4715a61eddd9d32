// docs/api/openapi.json against the server: the same routes, the same roles,
// and every documented route answers with a documented status.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <fstream>
#include <set>

#include "harness.hpp"
#include "icart/server/routes.hpp"

using namespace icart::test;
using nlohmann::json;

namespace {
json load_doc() {
  std::ifstream in(source_dir() / "docs" / "api" / "openapi.json");
  EXPECT_TRUE(in.good()) << "docs/api/openapi.json missing";
  return json::parse(in);
}
std::string upper(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}
}  // namespace

TEST(OpenApi, DocumentsExactlyTheServersRoutesWithTheirRoles) {
  const json doc = load_doc();
  ASSERT_EQ(doc["openapi"].get<std::string>().substr(0, 2), "3.");
  std::set<std::string> documented, served;
  std::map<std::string, std::string> doc_roles;
  for (auto& [path, ops] : doc["paths"].items()) {
    for (auto& [method, op] : ops.items()) {
      const std::string key = upper(method) + " " + path;
      documented.insert(key);
      doc_roles[key] = op.value("x-icart-role", "?");
    }
  }
  for (const auto& r : icart::server::routes()) {
    const std::string key = r.method + " " + r.path;
    served.insert(key);
    EXPECT_EQ(doc_roles[key], r.role) << key;
  }
  EXPECT_EQ(documented, served);
}

TEST(OpenApi, EveryDocumentedRouteAnswersWithADocumentedStatus) {
  const json doc = load_doc();
  TempDir dir;
  // Token 1 is a spare: every {id} below is 1, and DELETE /api/v1/tokens/1
  // must not revoke the admin token the rest of the routes are called with.
  make_token(dir.path / "garage.db", "viewer");
  const std::string admin = make_token(dir.path / "garage.db", "admin");
  ServerProc srv(dir.path);
  for (auto& [path, ops] : doc["paths"].items()) {
    for (auto& [method, op] : ops.items()) {
      std::string target = path;
      auto sub = [&](const std::string& from, const std::string& to) {
        if (auto p = target.find(from); p != std::string::npos) target.replace(p, from.size(), to);
      };
      sub("{id}", "1");
      sub("{plate}", "NONE-1");
      if (path == "/api/v1/events") continue;  // a stream; covered by Rest.Sse_StreamsJobChanges
      std::string body;
      if (method == "post" && path == "/api/v1/jobs") {
        body = R"({"kind":"park","plate":"DOC-1","car":{"length_m":4,"width_m":1.8},"entry_bay":"IN1"})";
      } else if (method == "post" && path == "/api/v1/tokens") {
        body = R"({"role":"viewer"})";
      }
      for (const std::string& token : {admin, std::string()}) {
        auto r = http(srv.http(), upper(method), target, token, body);
        EXPECT_NE(r.status, 405) << method << " " << target;
        EXPECT_TRUE(op["responses"].contains(std::to_string(r.status)))
            << upper(method) << " " << target << (token.empty() ? " (no token)" : "") << " answered "
            << r.status << ", which the document does not list: " << r.body;
      }
    }
  }
}
