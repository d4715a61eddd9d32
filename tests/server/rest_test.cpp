// REST endpoints against a real icart-server process: normal cases, errors,
// auth, SSE, hardening.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "harness.hpp"
#include "icart/db/store.hpp"

using namespace icart::test;
using nlohmann::json;

namespace {

std::string park(const std::string& plate, const std::string& extra = "") {
  return R"({"kind":"park","plate":")" + plate +
         R"(","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1")" + extra + "}";
}

class Rest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir;
    // Create the DB (and tokens) before the server starts.
    op_ = make_token(dir_->path / "garage.db", "operator");
    viewer_ = make_token(dir_->path / "garage.db", "viewer");
    admin_ = make_token(dir_->path / "garage.db", "admin");
    srv_ = new ServerProc(dir_->path);
  }
  static void TearDownTestSuite() {
    delete srv_;
    delete dir_;
  }
  static HttpResponse get(const std::string& target, const std::string& token = viewer_) {
    return http(srv_->http(), "GET", target, token);
  }
  static HttpResponse post(const std::string& target, const std::string& body, const std::string& token = op_) {
    return http(srv_->http(), "POST", target, token, body);
  }
  static std::size_t job_count() {
    auto r = get("/api/v1/jobs?limit=500");
    return json::parse(r.body)["jobs"].size();
  }
  static TempDir* dir_;
  static ServerProc* srv_;
  static std::string op_, viewer_, admin_;
};
TempDir* Rest::dir_ = nullptr;
ServerProc* Rest::srv_ = nullptr;
std::string Rest::op_, Rest::viewer_, Rest::admin_;

TEST_F(Rest, SubmitPark_Returns201AndTheJobIsStored) {
  auto r = post("/api/v1/jobs", park("SUB-1"));
  ASSERT_EQ(r.status, 201) << r.body;
  auto j = json::parse(r.body);
  EXPECT_EQ(j["state"], "queued");
  EXPECT_EQ(j["plate"], "SUB-1");
  const auto id = j["id"].get<int64_t>();
  auto g = get("/api/v1/jobs/" + std::to_string(id));
  ASSERT_EQ(g.status, 200);
  auto d = json::parse(g.body);
  EXPECT_EQ(d["plate"], "SUB-1");
  ASSERT_EQ(d["events"].size(), 1u);
  EXPECT_EQ(d["events"][0]["to"], "queued");
  auto v = get("/api/v1/vehicles/SUB-1");
  ASSERT_EQ(v.status, 200);
  EXPECT_EQ(json::parse(v.body)["state"], "parking");
}

// A declared mass is kept; a car without one is taken at the mass its
// size gives (layout::nominal_car_mass_kg: 1,410 kg for 4.5 x 1.8 m). Both
// show in the job and the vehicle.
TEST_F(Rest, SubmitPark_RecordsTheCarsDeclaredOrAssumedMass) {
  auto r = post("/api/v1/jobs", R"({"kind":"park","plate":"MASS-1","car":{"length_m":5.0,"width_m":1.9,"mass_kg":2300},"entry_bay":"IN1"})");
  ASSERT_EQ(r.status, 201) << r.body;
  EXPECT_EQ(json::parse(r.body)["car"]["mass_kg"], 2300.0);
  EXPECT_EQ(json::parse(get("/api/v1/vehicles/MASS-1").body)["car"]["mass_kg"], 2300.0);
  r = post("/api/v1/jobs", park("MASS-2"));
  ASSERT_EQ(r.status, 201) << r.body;
  const double assumed = json::parse(r.body)["car"]["mass_kg"];
  EXPECT_NEAR(assumed, 1225.0 + (4.5 * 1.8 - 4.2 * 1.75) * (1550.0 - 1225.0) / (4.75 * 1.825 - 4.2 * 1.75), 1e-9);
  const auto id = json::parse(r.body)["id"].get<int64_t>();
  EXPECT_EQ(json::parse(get("/api/v1/jobs/" + std::to_string(id)).body)["car"]["mass_kg"], assumed);
  EXPECT_EQ(json::parse(get("/api/v1/vehicles/MASS-2").body)["car"]["mass_kg"], assumed);
}

TEST_F(Rest, SubmitRetrieve_UnknownOrBusyCar) {
  auto r = post("/api/v1/jobs", R"({"kind":"retrieve","plate":"NOPE-1","exit_bay":"OUT1"})");
  EXPECT_EQ(r.status, 404);
  EXPECT_EQ(json::parse(r.body)["error"]["field"], "plate");
  ASSERT_EQ(post("/api/v1/jobs", park("BUSY-1")).status, 201);
  r = post("/api/v1/jobs", R"({"kind":"retrieve","plate":"BUSY-1","exit_bay":"OUT1"})");
  EXPECT_EQ(r.status, 409);
  EXPECT_EQ(json::parse(r.body)["error"]["code"], "vehicle_busy");
}

struct Bad {
  std::string body;
  int status;
  std::string field;
};

TEST_F(Rest, BadInput_NamesTheFieldAndChangesNothing) {
  ASSERT_EQ(post("/api/v1/jobs", park("HELD-1", R"(,"slot":"A01")")).status, 201);
  const std::size_t before = job_count();
  const std::vector<Bad> cases = {
      {park("X-1", R"(,"colour":"red")"), 400, "colour"},
      {R"({"kind":"park","plate":12,"car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1"})", 400, "plate"},
      {R"({"kind":"park","plate":"X-2","car":{"length_m":"long","width_m":1.8},"entry_bay":"IN1"})", 400, "car.length_m"},
      {R"({"kind":"park","plate":"X-3","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"NOWHERE"})", 422, "entry_bay"},
      {R"({"kind":"park","plate":"X-3","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"OUT1"})", 422, "entry_bay"},
      {park("X-4", R"(,"slot":"Z99")"), 422, "slot"},
      {park("X-5", R"(,"slot":"A01")"), 409, "slot"},
      {R"({"kind":"park","plate":"X-6","car":{"length_m":6.5,"width_m":1.8},"entry_bay":"IN1"})", 422, "car"},
      // The demo garage takes cars of up to 2,500 kg (max_car.mass_kg).
      {R"({"kind":"park","plate":"X-7","car":{"length_m":4.5,"width_m":1.8,"mass_kg":2600},"entry_bay":"IN1"})", 422,
       "car.mass_kg"},
      {R"({"kind":"park","plate":"X-8","car":{"length_m":4.5,"width_m":1.8,"mass_kg":300},"entry_bay":"IN1"})", 400,
       "car.mass_kg"},
      {park("HELD-1"), 409, "plate"},
      {R"({"kind":"retrieve","plate":"HELD-1","exit_bay":"NOWHERE"})", 422, "exit_bay"},
      {"{not json", 400, ""},
      {"", 400, ""},
  };
  for (const auto& c : cases) {
    auto r = post("/api/v1/jobs", c.body);
    EXPECT_EQ(r.status, c.status) << c.body << " -> " << r.body;
    auto e = json::parse(r.body, nullptr, false);
    ASSERT_FALSE(e.is_discarded()) << r.body;
    EXPECT_EQ(e["error"]["field"], c.field) << c.body;
    EXPECT_FALSE(e["error"]["message"].get<std::string>().empty());
  }
  EXPECT_EQ(job_count(), before);
  EXPECT_EQ(get("/api/v1/vehicles/X-5").status, 404);
}

TEST_F(Rest, ListJobs_FiltersByStateAndPaginates) {
  for (int i = 0; i < 5; ++i) ASSERT_EQ(post("/api/v1/jobs", park("PAGE-" + std::to_string(i))).status, 201);
  auto r = get("/api/v1/jobs?limit=2");
  ASSERT_EQ(r.status, 200);
  auto p = json::parse(r.body);
  ASSERT_EQ(p["jobs"].size(), 2u);
  ASSERT_TRUE(p["next_cursor"].is_number());
  auto r2 = get("/api/v1/jobs?limit=2&cursor=" + std::to_string(p["next_cursor"].get<int64_t>()));
  auto p2 = json::parse(r2.body);
  ASSERT_EQ(p2["jobs"].size(), 2u);
  EXPECT_GT(p2["jobs"][0]["id"].get<int64_t>(), p["jobs"][1]["id"].get<int64_t>());
  auto q = json::parse(get("/api/v1/jobs?state=queued&limit=500").body);
  for (const auto& j : q["jobs"]) EXPECT_EQ(j["state"], "queued");
  auto byplate = json::parse(get("/api/v1/jobs?plate=PAGE-3").body);
  ASSERT_EQ(byplate["jobs"].size(), 1u);
  EXPECT_EQ(get("/api/v1/jobs?state=flying").status, 400);
  EXPECT_EQ(get("/api/v1/jobs?limit=0").status, 400);
  EXPECT_EQ(get("/api/v1/jobs?cursor=x").status, 400);
  auto unk = get("/api/v1/jobs?colour=red");
  EXPECT_EQ(unk.status, 400);
  EXPECT_EQ(json::parse(unk.body)["error"]["field"], "colour");
}

TEST_F(Rest, GetJob_NotFoundAndBadId) {
  EXPECT_EQ(get("/api/v1/jobs/999999").status, 404);
  auto r = get("/api/v1/jobs/abc");
  EXPECT_EQ(r.status, 400);
  EXPECT_EQ(json::parse(r.body)["error"]["field"], "id");
  EXPECT_EQ(get("/api/v1/nothing").status, 404);
  EXPECT_EQ(http(srv_->http(), "DELETE", "/api/v1/jobs/1", op_).status, 405);
}

TEST_F(Rest, Cancel_QueuedJobEndsCancelledWithReason) {
  auto r = post("/api/v1/jobs", park("CAN-1"));
  ASSERT_EQ(r.status, 201);
  const auto id = std::to_string(json::parse(r.body)["id"].get<int64_t>());
  auto c = post("/api/v1/jobs/" + id + "/cancel", "");
  ASSERT_EQ(c.status, 200) << c.body;
  EXPECT_EQ(json::parse(c.body)["state"], "cancelled");
  EXPECT_FALSE(json::parse(c.body)["reason"].get<std::string>().empty());
  EXPECT_EQ(post("/api/v1/jobs/" + id + "/cancel", "").status, 409);
  EXPECT_EQ(post("/api/v1/jobs/987654/cancel", "").status, 404);
  EXPECT_EQ(post("/api/v1/jobs/" + id + "/cancel", "", viewer_).status, 403);
  // The car never entered: the plate is free for a new park.
  EXPECT_EQ(get("/api/v1/vehicles/CAN-1").status, 404);
  EXPECT_EQ(post("/api/v1/jobs", park("CAN-1")).status, 201);
  auto d = json::parse(get("/api/v1/jobs/" + id).body);
  ASSERT_EQ(d["events"].size(), 2u);
  EXPECT_EQ(d["events"][1]["from"], "queued");
  EXPECT_EQ(d["events"][1]["to"], "cancelled");
}

// A cancel of a job whose record says it is done is refused as for any
// ended job (409 job_finished) and changes nothing, even while the engine
// still holds the job under way: here its record moved on outside the engine,
// through another connection to the database.
TEST_F(Rest, Cancel_AJobWhoseRecordIsDoneIs409EvenWhileTheEngineHoldsItUnderWay) {
  auto r = post("/api/v1/jobs", park("MOVED-1"));
  ASSERT_EQ(r.status, 201) << r.body;
  const auto id = json::parse(r.body)["id"].get<int64_t>();
  {
    icart::db::Store outside((dir_->path / "garage.db").string());
    outside.write([&](icart::db::Tx& tx) {
      for (auto s = icart::api::JobState::queued; s != icart::api::JobState::done;) {
        const auto next = icart::api::next_normal_state(s);
        tx.set_job_state(id, s, next, "");
        s = next;
      }
    });
  }
  const auto c = post("/api/v1/jobs/" + std::to_string(id) + "/cancel", "");
  EXPECT_EQ(c.status, 409) << c.body;
  const auto e = json::parse(c.body, nullptr, false);
  EXPECT_EQ(e["error"]["code"], "job_finished") << c.body;
  EXPECT_EQ(e["error"]["field"], "id");
  EXPECT_NE(e["error"]["message"].get<std::string>().find("done"), std::string::npos) << c.body;
  const auto d = json::parse(get("/api/v1/jobs/" + std::to_string(id)).body);
  EXPECT_EQ(d["state"], "done");
  EXPECT_EQ(d["events"].size(), 9u);  // created, then the eight steps to done: no cancel
}

TEST_F(Rest, SlotsRobotsGarageVehicles) {
  auto s = get("/api/v1/slots");
  ASSERT_EQ(s.status, 200);
  auto slots = json::parse(s.body)["slots"];
  ASSERT_GT(slots.size(), 10u);
  EXPECT_TRUE(slots[0].contains("pose"));
  auto g = json::parse(get("/api/v1/garage").body);
  EXPECT_EQ(g["name"], "demo");
  EXPECT_EQ(g["slots"].get<std::size_t>(), slots.size());
  EXPECT_EQ(g["bays"].size(), 2u);
  auto robots = json::parse(get("/api/v1/robots").body)["robots"];
  ASSERT_EQ(robots.size(), 4u);
  EXPECT_EQ(robots[0]["status"], "offline");
  EXPECT_EQ(get("/api/v1/vehicles/NO-SUCH").status, 404);
  EXPECT_EQ(get("/api/v1/vehicles/A%2").status, 400);
}

TEST_F(Rest, Auth_NoTokenIs401WrongRoleIs403) {
  auto r = http(srv_->http(), "GET", "/api/v1/jobs");
  EXPECT_EQ(r.status, 401);
  EXPECT_EQ(r.headers["www-authenticate"], "Bearer");
  EXPECT_EQ(get("/api/v1/jobs", "icart_not_a_token").status, 401);
  EXPECT_EQ(post("/api/v1/jobs", park("AUTH-1"), viewer_).status, 403);
  EXPECT_EQ(get("/api/v1/vehicles/AUTH-1").status, 404);  // nothing stored
  // Tokens: admin only; a created token works at once with its role.
  EXPECT_EQ(post("/api/v1/tokens", R"({"role":"viewer"})", op_).status, 403);
  auto t = post("/api/v1/tokens", R"({"role":"viewer","label":"test"})", admin_);
  ASSERT_EQ(t.status, 201) << t.body;
  const std::string tok = json::parse(t.body)["token"];
  EXPECT_EQ(get("/api/v1/garage", tok).status, 200);
  EXPECT_EQ(post("/api/v1/jobs", park("AUTH-2"), tok).status, 403);
  EXPECT_EQ(post("/api/v1/tokens", R"({"role":"root"})", admin_).status, 400);
  // Admin can do what an operator can.
  EXPECT_EQ(post("/api/v1/jobs", park("AUTH-3"), admin_).status, 201);
}

TEST_F(Rest, Tokens_AreStoredHashed) {
  auto [rc, out] = run({"/usr/bin/sqlite3", srv_->db().string(), "SELECT token_hash FROM api_tokens"});
  if (rc == 127) GTEST_SKIP() << "sqlite3 CLI not installed";
  EXPECT_EQ(out.find(op_), std::string::npos);
  EXPECT_EQ(out.find(op_.substr(6)), std::string::npos);
}

TEST_F(Rest, HealthzAndMetrics) {
  auto h = http(srv_->http(), "GET", "/healthz");
  ASSERT_EQ(h.status, 200);
  EXPECT_EQ(json::parse(h.body)["status"], "ok");
  auto m = http(srv_->http(), "GET", "/metrics");
  ASSERT_EQ(m.status, 200);
  EXPECT_NE(m.headers["content-type"].find("text/plain"), std::string::npos);
  EXPECT_NE(m.body.find("icart_jobs{state=\"queued\"}"), std::string::npos);
  EXPECT_NE(m.body.find("icart_request_duration_ms_bucket"), std::string::npos);
}

TEST_F(Rest, Sse_StreamsJobChanges) {
  EXPECT_EQ(http(srv_->http(), "GET", "/api/v1/events").status, 401);
  Conn c(srv_->http());
  c.send_all(request_text("GET", "/api/v1/events", viewer_, ""));
  ASSERT_TRUE(c.read_until([](const std::string& b) { return b.find(": connected") != std::string::npos; }, 5s));
  EXPECT_NE(c.buffer().find("text/event-stream"), std::string::npos);
  ASSERT_EQ(post("/api/v1/jobs", park("SSE-1")).status, 201);
  ASSERT_TRUE(c.read_until([](const std::string& b) { return b.find("SSE-1") != std::string::npos; }, 5s));
  const auto& b = c.buffer();
  const auto at = b.find("event: job");
  ASSERT_NE(at, std::string::npos);
  const auto data = b.find("data: ", at);
  const auto end = b.find("\n", data);
  auto ev = json::parse(b.substr(data + 6, end - data - 6));
  EXPECT_EQ(ev["type"], "job");
  EXPECT_EQ(ev["job"]["state"], "queued");
}

TEST_F(Rest, Tcp_SameSchemaAndAuthAsRest) {
  Conn c(srv_->tcp());
  auto call = [&](const std::string& line) {
    c.buffer().clear();
    c.send_all(line + "\n");
    EXPECT_TRUE(c.read_until([](const std::string& b) { return b.find('\n') != std::string::npos; }, 5s));
    return json::parse(c.buffer().substr(0, c.buffer().find('\n')));
  };
  auto r = call(json{{"id", 1}, {"token", op_}, {"method", "POST"}, {"path", "/api/v1/jobs"},
                     {"body", json::parse(park("TCP-1"))}}.dump());
  EXPECT_EQ(r["id"], 1);
  ASSERT_EQ(r["status"], 201) << r.dump();
  const auto id = r["body"]["id"].get<int64_t>();
  auto g = call(json{{"id", "x"}, {"token", viewer_}, {"method", "GET"}, {"path", "/api/v1/jobs/" + std::to_string(id)}}.dump());
  EXPECT_EQ(g["status"], 200);
  EXPECT_EQ(g["body"]["plate"], "TCP-1");
  auto noauth = call(json{{"id", 2}, {"method", "POST"}, {"path", "/api/v1/jobs"}, {"body", json::parse(park("TCP-2"))}}.dump());
  EXPECT_EQ(noauth["status"], 401);
  auto wrong = call(json{{"id", 3}, {"token", viewer_}, {"method", "POST"}, {"path", "/api/v1/jobs"}, {"body", json::parse(park("TCP-2"))}}.dump());
  EXPECT_EQ(wrong["status"], 403);
  auto bad = call(json{{"id", 4}, {"token", op_}, {"method", "POST"}, {"path", "/api/v1/jobs"},
                       {"body", {{"kind", "park"}, {"plate", "TCP-3"}, {"wings", 2}}}}.dump());
  EXPECT_EQ(bad["status"], 400);
  EXPECT_EQ(bad["body"]["error"]["field"], "wings");
  auto junk = call("this is not json");
  EXPECT_EQ(junk["status"], 400);
  EXPECT_EQ(get("/api/v1/vehicles/TCP-2").status, 404);
}

// Text that is not UTF-8, percent-encoded or raw, names nothing and cannot be
// quoted back in JSON: a 400 naming the field (none of them needs a token to
// be refused), and nothing changes.
TEST_F(Rest, TextThatIsNotUtf8_Is400NamingTheFieldAndChangesNothing) {
  const std::size_t before = job_count();
  struct NotUtf8 {
    std::string method, target, token, field;
  };
  const std::vector<NotUtf8> cases = {
      {"GET", "/api/v1/vehicles/%FF", viewer_, "plate"},
      {"GET", "/api/v1/vehicles/%-1", viewer_, "plate"},       // not two hex digits (read as 0xFF)
      {"GET", "/api/v1/vehicles/%C3%28", viewer_, "plate"},    // a lead byte without its continuation
      {"GET", "/api/v1/vehicles/%ED%A0%80", viewer_, "plate"}, // a surrogate
      {"POST", "/api/v1/vehicles/%FF/clear", admin_, "plate"},
      {"GET", "/api/v1/jobs?%FF=1", viewer_, "query"},
      {"GET", "/api/v1/jobs?plate=%FF", viewer_, "plate"},
      {"GET", "/api/v1/jobs?%FF=1", "", "query"},
      {"GET", "/api/v1/\xFF", "", "path"},
      {"GET", "/api/v1/vehicles/\xFF", viewer_, "path"},
      {"POST", "/api/v1/jobs/\xFF/cancel", op_, "path"},
      {"GET", "/\xFF", "", "path"},  // the dashboard's files
      {"GET", "/%FF", "", "path"},
  };
  for (const auto& c : cases) {
    const auto r = http(srv_->http(), c.method, c.target, c.token);
    EXPECT_EQ(r.status, 400) << c.method << " " << c.target << " -> " << r.body;
    const auto e = json::parse(r.body, nullptr, false);
    ASSERT_FALSE(e.is_discarded()) << c.target << " -> " << r.body;
    EXPECT_EQ(e["error"]["code"], "invalid_value") << c.target;
    EXPECT_EQ(e["error"]["field"], c.field) << c.target;
    EXPECT_FALSE(e["error"]["message"].get<std::string>().empty());
  }
  const auto body = post("/api/v1/jobs", park("NOT-\xFF"));
  EXPECT_EQ(body.status, 400) << body.body;
  EXPECT_EQ(json::parse(body.body)["error"]["code"], "malformed_json");
  EXPECT_EQ(job_count(), before);
  EXPECT_EQ(get("/healthz").status, 200);
}

/// One line on the TCP port and its answer (discarded: null JSON if none).
json tcp_call(Conn& c, const std::string& line) {
  c.send_all(line + "\n");
  EXPECT_TRUE(c.read_until([](const std::string& b) { return b.find('\n') != std::string::npos; }, 5s)) << line;
  const std::size_t nl = c.buffer().find('\n');
  const json r = json::parse(c.buffer().substr(0, nl), nullptr, false);
  c.buffer().erase(0, nl == std::string::npos ? nl : nl + 1);
  return r;
}

// On the TCP port such a line is answered with an error line, and the
// connection goes on answering the lines after it.
TEST_F(Rest, Tcp_ALineThatIsNotUtf8IsAnsweredAndTheConnectionStaysOpen) {
  Conn c(srv_->tcp());
  auto call = [&](const std::string& line) { return tcp_call(c, line); };
  const auto raw = call("{\"id\":1,\"method\":\"GET\",\"path\":\"/api/v1/\xFF\"}");
  EXPECT_EQ(raw["status"], 400) << raw.dump();
  EXPECT_EQ(raw["body"]["error"]["code"], "malformed_json");
  const auto plate = call(json{{"id", 2}, {"token", viewer_}, {"method", "GET"}, {"path", "/api/v1/vehicles/%FF"}}.dump());
  EXPECT_EQ(plate["id"], 2);
  EXPECT_EQ(plate["status"], 400) << plate.dump();
  EXPECT_EQ(plate["body"]["error"]["field"], "plate");
  const auto key = call(json{{"id", 3}, {"token", viewer_}, {"method", "GET"}, {"path", "/api/v1/jobs?%FF=1"}}.dump());
  EXPECT_EQ(key["status"], 400) << key.dump();
  EXPECT_EQ(key["body"]["error"]["field"], "query");
  const auto next = call(json{{"id", 4}, {"method", "GET"}, {"path", "/healthz"}}.dump());
  EXPECT_EQ(next["id"], 4);
  EXPECT_EQ(next["status"], 200) << next.dump();
  EXPECT_FALSE(c.closed());
}

// A line that is refused keeps the id it carried, so the caller can tell
// which request the error answers; a line that is no JSON object has none.
TEST_F(Rest, Tcp_ARefusedLineEchoesItsId) {
  Conn c(srv_->tcp());
  auto call = [&](const std::string& line) { return tcp_call(c, line); };
  const auto method = call(R"({"id":"m-1","method":"DELETE","path":"/healthz"})");
  EXPECT_EQ(method["status"], 400) << method.dump();
  EXPECT_EQ(method["id"], "m-1");
  EXPECT_EQ(method["body"]["error"]["field"], "method");
  const auto field = call(R"({"id":5,"verb":"GET"})");
  EXPECT_EQ(field["status"], 400) << field.dump();
  EXPECT_EQ(field["id"], 5);
  EXPECT_EQ(field["body"]["error"]["field"], "verb");
  const auto missing = call(R"({"id":6,"method":"GET"})");
  EXPECT_EQ(missing["id"], 6);
  EXPECT_EQ(missing["body"]["error"]["field"], "path");
  const auto none = call("[6]");
  EXPECT_EQ(none["status"], 400);
  EXPECT_TRUE(none["id"].is_null()) << none.dump();
}

TEST_F(Rest, Hardening_BodyLimitIs413) {
  const std::string big(70 * 1024, 'x');
  auto r = post("/api/v1/jobs", "{\"plate\":\"" + big + "\"}");
  EXPECT_EQ(r.status, 413);
}

// ---- hardening that needs its own server settings

TEST(Hardening, IdleConnectionIsClosedAfterTheHeaderTimeout) {
  TempDir d;
  ServerProc srv(d.path, {"--header-timeout-ms", "300"});
  Conn c(srv.http());
  c.send_all("GET /healthz HTTP/1.1\r\nHost: x\r\n");  // never finishes the headers
  const auto t0 = std::chrono::steady_clock::now();
  c.read_until([](const std::string&) { return false; }, 5s);
  EXPECT_TRUE(c.closed());
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 4s);
}

// Idle connections would make room (the oldest waiting one is evicted):
// event streams do not.
TEST(Hardening, ConnectionsOverTheLimitAreRefusedWhenNoneWaits) {
  TempDir d;
  const std::string viewer = make_token(d.path / "garage.db", "viewer");
  ServerProc srv(d.path, {"--max-connections", "3", "--reserved-connections", "0"});
  std::vector<std::unique_ptr<Conn>> held;
  for (int i = 0; i < 3; ++i) {
    held.push_back(std::make_unique<Conn>(srv.http()));
    held.back()->send_all(request_text("GET", "/api/v1/events", viewer, ""));
    ASSERT_TRUE(held.back()->read_until(
        [](const std::string& b) { return b.find(": connected") != std::string::npos; }, 5s));
  }
  Conn extra(srv.http());
  extra.send_all(request_text("GET", "/healthz", "", ""));
  auto r = read_response(extra, 3s);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 503);
  held.clear();
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(http(srv.http(), "GET", "/healthz").status, 200);
}

TEST(Hardening, SigtermShutsDownCleanly) {
  TempDir d;
  ServerProc srv(d.path);
  EXPECT_EQ(srv.terminate(), 0);
}

}  // namespace
