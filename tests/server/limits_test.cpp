// Limits that keep the garage reachable (docs/server.md "Hardening"): a
// budget of connections per listener and per client address, eviction of the
// oldest waiting connection at the cap, a reserve on the HTTP port for
// /healthz and valid tokens, deadlines for a whole handshake, limits on event
// streams, and one framing of a request body. Against a real server process.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/resource.h>

#include <cerrno>
#include <memory>

#include "robot_client.hpp"

using namespace icart::test;
using nlohmann::json;

// Named: the unity build puts this file together with others (their
// anonymous namespaces would merge with this one).
namespace limits_test {

const std::string kSecret = "r1-secret-0123456789abcdef";

/// How long past a deadline the server may take to act on it on a loaded
/// machine (ctest -j2 on 2 shared cores, other engineers' builds): a timer's
/// wake-up and one strand hand-over, with a wide margin.
constexpr auto kDeadlineAllowance = 2s;

/// A connection from a loopback address of the test's choosing: Linux routes
/// all of 127.0.0.0/8 to lo, so a socket may bind any of them.
class BoundConn {
 public:
  BoundConn(const std::string& source, unsigned short port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd_ < 0) throw std::runtime_error(std::string("socket: ") + std::strerror(errno));
    sockaddr_in from{};
    from.sin_family = AF_INET;
    ::inet_pton(AF_INET, source.c_str(), &from.sin_addr);
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(port);
    to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&from), sizeof from) != 0 ||
        ::connect(fd_, reinterpret_cast<sockaddr*>(&to), sizeof to) != 0) {
      const std::string why = std::strerror(errno);
      ::close(fd_);
      throw std::runtime_error("connect from " + source + ": " + why);
    }
  }
  ~BoundConn() { ::close(fd_); }
  BoundConn(const BoundConn&) = delete;
  BoundConn& operator=(const BoundConn&) = delete;

  /// Whether the server closed the connection within `timeout`; what it sent
  /// meanwhile is appended to received().
  bool closed_within(std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      pollfd p{fd_, POLLIN, 0};
      if (left.count() <= 0 || ::poll(&p, 1, static_cast<int>(left.count())) <= 0) return false;
      char buf[4096];
      const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
      if (n <= 0) return true;  // EOF, or a reset
      received_.append(buf, static_cast<std::size_t>(n));
    }
  }
  const std::string& received() const { return received_; }

 private:
  int fd_ = -1;
  std::string received_;
};

/// Raises this process's soft limit of open files to its hard limit (the
/// server it starts inherits it and raises its own too); returns the limit.
std::size_t raise_open_files() {
  rlimit lim{};
  ::getrlimit(RLIMIT_NOFILE, &lim);
  lim.rlim_cur = lim.rlim_max;
  ::setrlimit(RLIMIT_NOFILE, &lim);
  ::getrlimit(RLIMIT_NOFILE, &lim);
  return static_cast<std::size_t>(lim.rlim_cur);
}

std::uint64_t metric(const std::string& text, const std::string& series) {
  const auto at = text.find("\n" + series + " ");
  if (at == std::string::npos) throw std::runtime_error("no metric " + series);
  return std::stoull(text.substr(at + series.size() + 2));
}
std::string on(const char* listener) { return std::string("{listener=\"") + listener + "\"}"; }
std::string refused(const char* listener, const char* reason) {
  return std::string("icart_connections_refused_total{listener=\"") + listener + "\",reason=\"" + reason + "\"}";
}

std::string park(const std::string& plate) {
  return R"({"kind":"park","plate":")" + plate + R"(","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1"})";
}

/// One NDJSON request on the plain TCP port; the reply's status.
int line_status(unsigned short port, const std::string& token, const std::string& path) {
  Conn c(port);
  c.send_all(json{{"id", 1}, {"token", token}, {"method", "GET"}, {"path", path}}.dump() + "\n");
  if (!c.read_until([](const std::string& b) { return b.find('\n') != std::string::npos; }, 10s)) return 0;
  return json::parse(c.buffer().substr(0, c.buffer().find('\n')))["status"].get<int>();
}

// ---------------------------------------------------------------- the flood

// The probe of issue 19: 1,100 idle, unauthenticated connections on each
// port. They come from 127.0.0.2-127.0.0.10, address after address, each
// address up to its limit; the real clients come from 127.0.0.1.
constexpr std::size_t kMaxConnections = 1024;  // per listener (the default)
constexpr std::size_t kReserve = 64;           // HTTP (the default)
constexpr std::size_t kPerAddress = 120;       // 8 addresses x 120 = 960 = the ordinary HTTP slots
constexpr std::size_t kFloodPerPort = 1100;
constexpr std::size_t kFloodAddresses = 9;
constexpr std::size_t kTriesPerAddress = kFloodPerPort / kFloodAddresses;  // 122, the last one 124
/// The flood must outlive the test (a few seconds): its connections wait
/// this long for headers, a handshake, a line.
constexpr auto kFloodDeadline = "30000";

std::size_t tries_of(std::size_t address_index) {
  return address_index + 1 < kFloodAddresses ? kTriesPerAddress
                                             : kFloodPerPort - (kFloodAddresses - 1) * kTriesPerAddress;
}
/// What the rules make of the flood: an address gets at most kPerAddress; at
/// the cap each newcomer evicts the oldest waiting connection (the first
/// addresses', never the one still connecting).
std::size_t expected_refused_per_address() {
  std::size_t n = 0;
  for (std::size_t a = 0; a < kFloodAddresses; ++a) n += tries_of(a) > kPerAddress ? tries_of(a) - kPerAddress : 0;
  return n;  // 8 x 2 + 4 = 20
}
std::size_t expected_evicted() { return kFloodPerPort - expected_refused_per_address() - kMaxConnections; }  // 56

std::vector<std::unique_ptr<BoundConn>> flood(unsigned short port) {
  std::vector<std::unique_ptr<BoundConn>> conns;
  for (std::size_t a = 0; a < kFloodAddresses; ++a) {
    const std::string source = "127.0.0." + std::to_string(a + 2);
    for (std::size_t i = 0; i < tries_of(a); ++i) conns.push_back(std::make_unique<BoundConn>(source, port));
  }
  return conns;
}

TEST(Limits, AFloodOfIdleConnectionsOnEveryPortLeavesRobotsOperatorsAndHealthzThrough) {
  // 3 x 1,100 client sockets here, as many in the server, and its own.
  const std::size_t files_needed = 2 * 3 * kFloodPerPort + 256;
  ASSERT_GE(raise_open_files(), files_needed) << "the hard limit of open files is too low for this test";
  TempDir d;
  add_robot(d.path / "garage.db", "R1", kSecret, d.path);
  const std::string op = make_token(d.path / "garage.db", "operator");
  const std::string viewer = make_token(d.path / "garage.db", "viewer");
  ServerProc srv(d.path, {"--max-connections", std::to_string(kMaxConnections), "--reserved-connections",
                          std::to_string(kReserve), "--max-connections-per-address", std::to_string(kPerAddress),
                          "--header-timeout-ms", kFloodDeadline, "--handshake-timeout-ms", kFloodDeadline,
                          "--read-timeout-ms", kFloodDeadline});
  const auto t0 = std::chrono::steady_clock::now();
  auto http_flood = flood(srv.http());
  auto tcp_flood = flood(srv.tcp());
  auto robot_flood = flood(srv.robots());

  // Until the server has taken in every flood connection (the viewer's
  // /metrics requests are served in the reserve; each is one more accepted).
  std::string m;
  std::size_t polls = 0;
  auto taken_in = [&](const char* l) {
    return metric(m, "icart_connections_accepted_total" + on(l)) + metric(m, refused(l, "per_address")) +
           metric(m, refused(l, "full"));
  };
  const auto settle_deadline = std::chrono::steady_clock::now() + 30s;
  do {
    std::this_thread::sleep_for(50ms);
    ++polls;
    m = http(srv.http(), "GET", "/metrics", viewer).body;
  } while ((taken_in("http") < kFloodPerPort + polls || taken_in("tcp") < kFloodPerPort ||
            taken_in("robots") < kFloodPerPort) &&
           std::chrono::steady_clock::now() < settle_deadline);
  for (const char* l : {"tcp", "robots"}) {
    EXPECT_EQ(taken_in(l), kFloodPerPort) << l;
    EXPECT_EQ(metric(m, refused(l, "per_address")), expected_refused_per_address()) << l;
    EXPECT_EQ(metric(m, "icart_connections_evicted_total" + on(l)), expected_evicted()) << l;
    EXPECT_EQ(metric(m, refused(l, "full")), 0u) << l;
  }
  EXPECT_EQ(metric(m, refused("http", "per_address")), expected_refused_per_address());
  EXPECT_GE(metric(m, "icart_connections_evicted_total" + on("http")), expected_evicted());
  const auto flood_time = std::chrono::steady_clock::now() - t0;

  // The real clients, from 127.0.0.1, while the flood holds every port.
  EXPECT_EQ(http(srv.http(), "GET", "/healthz").status, 200);
  const auto submitted = http(srv.http(), "POST", "/api/v1/jobs", op, park("FLOOD-1"));
  EXPECT_EQ(submitted.status, 201) << submitted.body;
  EXPECT_EQ(line_status(srv.tcp(), viewer, "/api/v1/jobs"), 200);
  RobotClient robot(srv.robots());
  const auto auth = robot.authenticate("R1", kSecret);
  ASSERT_TRUE(auth);
  EXPECT_TRUE(auth->ok) << auth->reason;
  // In the reserve, a request that is neither /healthz nor authenticated is
  // refused rather than served.
  const auto anonymous = http(srv.http(), "GET", "/api/v1/jobs");
  EXPECT_EQ(anonymous.status, 503);
  EXPECT_EQ(json::parse(anonymous.body)["error"]["code"], "too_many_connections");

  // The flood was still there: each real client evicted at most one of its
  // connections, and at most two were open on a port at once.
  constexpr std::size_t kRealClientsAtOnce = 2;
  m = http(srv.http(), "GET", "/metrics", viewer).body;
  for (const char* l : {"http", "tcp", "robots"}) {
    EXPECT_GE(metric(m, "icart_connections" + on(l)), kMaxConnections - kRealClientsAtOnce) << l;
  }
  std::printf("[ measured ] 3 x %zu flood connections taken in after %.2f s, real clients served after %.2f s\n",
              kFloodPerPort, std::chrono::duration<double>(flood_time).count(),
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
}

// ---------------------------------------------------------------- deadlines

TEST(Limits, ARobotThatTricklesItsHandshakeIsClosedAtTheHandshakeDeadline) {
  constexpr auto kHandshake = 1000ms;
  constexpr auto kByteEvery = 100ms;  // ten bytes per deadline: a per-read timeout would never fire
  TempDir d;
  ServerProc srv(d.path, {"--handshake-timeout-ms", std::to_string(kHandshake.count())});
  Conn c(srv.robots());
  const auto t0 = std::chrono::steady_clock::now();
  const std::string hello =
      icart::api::encode_frame(rp::encode(rp::Hello{"R1", rp::kProtocolVersion, "127.0.0.1:0"}));
  std::size_t sent = 0;
  while (!c.closed() && std::chrono::steady_clock::now() - t0 < kHandshake + kDeadlineAllowance) {
    if (sent < hello.size()) c.send_all(hello.substr(sent++, 1));
    c.buffer() += c.read_some(kByteEvery);
  }
  EXPECT_TRUE(c.closed()) << "still open " << kHandshake.count() << " ms + the allowance after connecting";
  EXPECT_LT(sent, hello.size()) << "the hello was never complete";
  EXPECT_TRUE(c.buffer().empty()) << "no challenge for an incomplete hello";
}

TEST(Limits, HttpHeadersMustArriveWithinTheHeaderDeadlineHoweverTheyTrickle) {
  constexpr auto kHeaders = 1000ms;
  constexpr auto kByteEvery = 100ms;
  TempDir d;
  ServerProc srv(d.path, {"--header-timeout-ms", std::to_string(kHeaders.count())});
  for (const bool after_a_request : {false, true}) {
    Conn c(srv.http());
    if (after_a_request) {  // keep-alive: the deadline runs from the previous response
      c.send_all(request_text("GET", "/healthz", "", ""));
      const auto r = read_response(c);
      ASSERT_TRUE(r);
      EXPECT_EQ(r->status, 200);
    }
    const auto t0 = std::chrono::steady_clock::now();
    const std::string head = "GET /healthz HTTP/1.1\r\nHost: x\r\nX-Padding: " + std::string(200, 'a') + "\r\n\r\n";
    std::size_t sent = 0;
    while (!c.closed() && std::chrono::steady_clock::now() - t0 < kHeaders + kDeadlineAllowance) {
      if (sent < head.size()) c.send_all(head.substr(sent++, 1));
      c.buffer() += c.read_some(kByteEvery);
    }
    EXPECT_TRUE(c.closed()) << "after a request: " << after_a_request;
    EXPECT_LT(sent, head.size());
  }
}

// ---------------------------------------------------------------- budgets

TEST(Limits, EachAddressHasItsOwnLimitOnEachListener) {
  constexpr std::size_t kLimit = 2;
  TempDir d;
  add_robot(d.path / "garage.db", "R1", kSecret, d.path);
  ServerProc srv(d.path, {"--max-connections-per-address", std::to_string(kLimit)});
  for (const unsigned short port : {srv.http(), srv.tcp(), srv.robots()}) {
    std::vector<std::unique_ptr<BoundConn>> held;
    for (std::size_t i = 0; i < kLimit; ++i) held.push_back(std::make_unique<BoundConn>("127.0.0.2", port));
    BoundConn extra("127.0.0.2", port);
    EXPECT_TRUE(extra.closed_within(5s)) << "port " << port;
    for (auto& h : held) EXPECT_FALSE(h->closed_within(100ms)) << "port " << port;
    if (port == srv.http()) {
      EXPECT_EQ(extra.received().substr(0, 12), "HTTP/1.1 429");
      EXPECT_NE(extra.received().find("too_many_connections_from_address"), std::string::npos) << extra.received();
    }
  }
  // Another address is not held back by them.
  EXPECT_EQ(http(srv.http(), "GET", "/healthz").status, 200);
  RobotClient robot(srv.robots());
  const auto auth = robot.authenticate("R1", kSecret);
  ASSERT_TRUE(auth);
  EXPECT_TRUE(auth->ok);
}

TEST(Limits, AtTheCapTheOldestWaitingConnectionMakesRoomButNoAuthenticatedRobot) {
  constexpr std::size_t kCap = 4;
  TempDir d;
  add_robot(d.path / "garage.db", "R1", kSecret, d.path);
  ServerProc srv(d.path, {"--max-connections", std::to_string(kCap), "--reserved-connections", "1",
                          "--heartbeat-timeout-ms", "10000"});
  {  // HTTP
    std::vector<std::unique_ptr<BoundConn>> idle;
    for (std::size_t i = 0; i < kCap; ++i) {
      idle.push_back(std::make_unique<BoundConn>("127.0.0.2", srv.http()));
      std::this_thread::sleep_for(20ms);  // so that they wait in this order
    }
    EXPECT_EQ(http(srv.http(), "GET", "/healthz").status, 200);
    EXPECT_TRUE(idle[0]->closed_within(5s)) << "the oldest makes room";
    for (std::size_t i = 1; i < kCap; ++i) EXPECT_FALSE(idle[i]->closed_within(100ms)) << i;
  }
  // Robots: the authenticated robot is never the one evicted.
  RobotClient robot(srv.robots());
  ASSERT_TRUE(robot.authenticate("R1", kSecret)->ok);
  std::vector<std::unique_ptr<BoundConn>> idle;
  for (std::size_t i = 0; i < kCap; ++i) {
    idle.push_back(std::make_unique<BoundConn>("127.0.0.2", srv.robots()));
    std::this_thread::sleep_for(20ms);
  }
  EXPECT_TRUE(idle[0]->closed_within(5s)) << "the cap was reached by the last one";
  robot.send(rp::Heartbeat{1});
  EXPECT_TRUE(robot.expect<rp::HeartbeatAck>());
}

TEST(Limits, EventStreamsAreLimitedPerTokenAndInAll) {
  TempDir d;
  const std::string a = make_token(d.path / "garage.db", "viewer");
  const std::string b = make_token(d.path / "garage.db", "viewer");
  const std::string c = make_token(d.path / "garage.db", "viewer");
  ServerProc srv(d.path, {"--max-sse-streams", "3", "--max-sse-per-token", "2"});
  auto stream = [&](const std::string& token) {
    auto conn = std::make_unique<Conn>(srv.http());
    conn->send_all(request_text("GET", "/api/v1/events", token, ""));
    return conn;
  };
  auto connected = [](Conn& conn) {
    return conn.read_until([](const std::string& s) { return s.find(": connected") != std::string::npos; }, 5s);
  };
  auto refusal = [](Conn& conn) {
    const auto r = read_response(conn);
    return r ? std::pair{r->status, json::parse(r->body)["error"]["code"].get<std::string>()}
             : std::pair{0, std::string()};
  };
  auto a1 = stream(a), a2 = stream(a);
  ASSERT_TRUE(connected(*a1));
  ASSERT_TRUE(connected(*a2));
  auto a3 = stream(a);
  EXPECT_EQ(refusal(*a3), (std::pair{429, std::string("too_many_streams_for_token")}));
  auto b1 = stream(b);
  ASSERT_TRUE(connected(*b1));
  auto c1 = stream(c);
  EXPECT_EQ(refusal(*c1), (std::pair{503, std::string("too_many_streams")}));
  EXPECT_EQ(http(srv.http(), "GET", "/healthz").status, 200);
  a1.reset();  // a stream's end frees its place
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  while (metric(http(srv.http(), "GET", "/metrics").body, "icart_sse_clients") > 2 &&
         std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(20ms);
  }
  auto c2 = stream(c);
  EXPECT_TRUE(connected(*c2));
  const std::string m = http(srv.http(), "GET", "/metrics").body;
  EXPECT_EQ(metric(m, "icart_sse_refused_total{limit=\"per_token\"}"), 1u);
  EXPECT_EQ(metric(m, "icart_sse_refused_total{limit=\"total\"}"), 1u);
}

TEST(Limits, BadLimitsAreRefusedAtStart) {
  TempDir d;
  auto [rc, out] = run({server_bin(), "--garage", demo_garage(), "--db", (d.path / "g.db").string(), "--http",
                        "0", "--tcp", "0", "--robots", "0", "--max-connections", "10", "--reserved-connections",
                        "10"});
  EXPECT_EQ(rc, 1);
}

// ---------------------------------------------------------------- framing

/// Sends `text`; returns what came back until the server closed (or 5 s).
std::pair<std::string, bool> exchange(unsigned short port, const std::string& text) {
  Conn c(port);
  c.send_all(text);
  c.read_until([](const std::string&) { return false; }, 5s);
  return {c.buffer(), c.closed()};
}

std::size_t responses_in(const std::string& s) {
  std::size_t n = 0;
  for (auto at = s.find("HTTP/1.1 "); at != std::string::npos; at = s.find("HTTP/1.1 ", at + 1)) ++n;
  return n;
}

TEST(HttpFraming, TransferEncodingOtherThanExactlyChunkedIsRefusedAndTheConnectionClosed) {
  TempDir d;
  const std::string op = make_token(d.path / "garage.db", "operator");
  ServerProc srv(d.path);
  // What a front end that takes the last coding (identity) would pass on as
  // one request: with the body run as a second one, a smuggled request.
  const std::string smuggled = "GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n";
  for (const std::string te : {"chunked, identity", "identity", "gzip, chunked", "chunked;x=1", "Chunked, gzip"}) {
    const auto [got, closed] = exchange(
        srv.http(), "POST /api/v1/jobs HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + op +
                        "\r\nTransfer-Encoding: " + te + "\r\n\r\n" + smuggled);
    EXPECT_EQ(got.substr(0, 12), "HTTP/1.1 400") << te << ": " << got;
    EXPECT_EQ(responses_in(got), 1u) << te << ": the body was not run as a request";
    EXPECT_TRUE(closed) << te;
  }
  {  // Two Transfer-Encoding fields.
    const auto [got, closed] = exchange(srv.http(),
                                        "POST /api/v1/jobs HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: gzip\r\n"
                                        "Transfer-Encoding: chunked\r\n\r\n0\r\n\r\n" + smuggled);
    EXPECT_EQ(got.substr(0, 12), "HTTP/1.1 400") << got;
    EXPECT_EQ(responses_in(got), 1u);
    EXPECT_TRUE(closed);
  }
}

TEST(HttpFraming, ContentLengthTogetherWithTransferEncodingIsRefused) {
  TempDir d;
  ServerProc srv(d.path);
  const std::string smuggled = "GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n";
  for (const std::string fields : {"Content-Length: 5\r\nTransfer-Encoding: chunked\r\n",
                                   "Transfer-Encoding: chunked\r\nContent-Length: 5\r\n",
                                   "Transfer-Encoding: identity\r\nContent-Length: 5\r\n"}) {
    const auto [got, closed] =
        exchange(srv.http(), "POST /api/v1/jobs HTTP/1.1\r\nHost: x\r\n" + fields + "\r\n0\r\n\r\n" + smuggled);
    EXPECT_EQ(got.substr(0, 12), "HTTP/1.1 400") << fields << got;
    EXPECT_EQ(responses_in(got), 1u) << fields;
    EXPECT_TRUE(closed) << fields;
  }
}

TEST(HttpFraming, AChunkedBodyIsTaken) {
  TempDir d;
  const std::string op = make_token(d.path / "garage.db", "operator");
  ServerProc srv(d.path);
  const std::string body = park("CHUNK-1");
  const std::string half = body.substr(0, body.size() / 2), rest = body.substr(body.size() / 2);
  auto hex = [](std::size_t n) {
    char b[16];
    std::snprintf(b, sizeof b, "%zx", n);
    return std::string(b);
  };
  Conn c(srv.http());
  c.send_all("POST /api/v1/jobs HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + op +
             "\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n" + hex(half.size()) + "\r\n" +
             half + "\r\n" + hex(rest.size()) + "\r\n" + rest + "\r\n0\r\n\r\n");
  const auto r = read_response(c);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 201) << r->body;
}

}  // namespace limits_test
