// Limits that keep the garage reachable (docs/server.md "Hardening"):
// deadlines for a whole handshake, and one framing of a request body.
// Against a real server process.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <memory>

#include "robot_client.hpp"

using namespace icart::test;
using nlohmann::json;

// Named: the unity build puts this file together with others (their
// anonymous namespaces would merge with this one).
namespace limits_test {

/// How long past a deadline the server may take to act on it on a loaded
/// machine (ctest -j2 on 2 shared cores, other engineers' builds): a timer's
/// wake-up and one strand hand-over, with a wide margin.
constexpr auto kDeadlineAllowance = 2s;

std::string park(const std::string& plate) {
  return R"({"kind":"park","plate":")" + plate + R"(","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"IN1"})";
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

TEST(Framing, TransferEncodingOtherThanExactlyChunkedIsRefusedAndTheConnectionClosed) {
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

TEST(Framing, ContentLengthTogetherWithTransferEncodingIsRefused) {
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

TEST(Framing, AChunkedBodyIsTaken) {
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
