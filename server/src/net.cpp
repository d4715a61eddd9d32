#include "net.hpp"

#include <boost/asio/dispatch.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/read_until.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <spdlog/spdlog.h>

#include <sys/resource.h>

#include <array>
#include <deque>
#include <utility>

#include "icart/api/crypto.hpp"
#include "icart/api/framing.hpp"

namespace icart::server {
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using Clock = std::chrono::steady_clock;

namespace {

std::string err_body(int status, const char* code, const std::string& msg, const std::string& field = "") {
  return api::encode(api::ApiError{status, code, field, msg});
}

/// A session's place in its listener's table (counted at accept) for the
/// session's lifetime, and its mark while it waits and may be evicted. Used on
/// the session's strand only.
class ConnSlot {
 public:
  ConnSlot(std::shared_ptr<ListenerCtx> c, std::string address) : ctx_(std::move(c)), address_(std::move(address)) {
    ++ctx_->metrics.conn_open[ctx_->listener];
  }
  ~ConnSlot() {
    stop_waiting();
    ctx_->conns.release(address_);
    --ctx_->metrics.conn_open[ctx_->listener];
  }
  ConnSlot(const ConnSlot&) = delete;
  ConnSlot& operator=(const ConnSlot&) = delete;

  void start_waiting(std::weak_ptr<Evictable> session) {
    stop_waiting();
    key_ = ctx_->conns.wait(std::move(session));
  }
  void stop_waiting() {
    if (key_ != 0) ctx_->conns.unwait(std::exchange(key_, 0));
  }
  /// Whether an eviction under `key` still applies: the session has waited
  /// ever since (the table has already dropped its mark).
  bool take_eviction(std::uint64_t key) {
    if (key == 0 || key != key_) return false;
    key_ = 0;
    return true;
  }

 private:
  std::shared_ptr<ListenerCtx> ctx_;
  std::string address_;
  std::uint64_t key_ = 0;
};

/// Request smuggling: a proxy in front may frame a body differently from us.
/// Only one framing is taken: no Transfer-Encoding, or exactly `chunked`
/// without Content-Length.
std::optional<std::string> framing_refusal(const http::request_header<>& h) {
  const std::size_t encodings = h.count(http::field::transfer_encoding);
  if (encodings == 0) return std::nullopt;
  if (encodings > 1 || !beast::iequals(h[http::field::transfer_encoding], "chunked")) {
    return err_body(400, "bad_transfer_encoding", "Transfer-Encoding other than exactly chunked",
                    "Transfer-Encoding");
  }
  if (h.count(http::field::content_length) > 0) {
    return err_body(400, "bad_transfer_encoding", "Content-Length together with Transfer-Encoding",
                    "Content-Length");
  }
  return std::nullopt;
}

std::string bearer_token(const http::request_header<>& h) {
  const auto auth = h[http::field::authorization];
  if (auth.size() > 7 && (auth.substr(0, 7) == "Bearer " || auth.substr(0, 7) == "bearer ")) {
    return std::string(auth.substr(7));
  }
  return {};
}

std::string_view path_of(std::string_view target) { return target.substr(0, target.find('?')); }

// ================================================================ HTTP

class HttpSession : public Evictable, public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket&& s, std::shared_ptr<ListenerCtx> ctx, std::string address)
      : stream_(std::move(s)), ctx_(ctx), slot_(ctx, std::move(address)) {
    ++ctx_->metrics.http_open;
  }
  ~HttpSession() override {
    --ctx_->metrics.http_open;
    if (sub_) ctx_->hub.unsubscribe(sub_);
    if (sse_) {
      --ctx_->metrics.sse_clients;
      ctx_->sse->close(sse_token_);
    }
  }

  void run() {
    asio::dispatch(stream_.get_executor(), [self = shared_from_this()] { self->do_read(); });
  }
  void evict(std::uint64_t key) override {
    asio::post(stream_.get_executor(), [self = shared_from_this(), key] {
      if (self->slot_.take_eviction(key)) self->close();
    });
  }

 private:
  // A request's headers must arrive within the header timeout of the
  // connection's start or of the previous response, however they trickle in;
  // its body, if any, within the read timeout after them.
  void do_read() {
    if (ctx_->stopping) return close();
    parser_.emplace();
    parser_->body_limit(ctx_->limits.body_limit);
    parser_->header_limit(static_cast<std::uint32_t>(ctx_->limits.header_limit));
    slot_.start_waiting(weak_from_this());
    stream_.expires_after(ctx_->limits.header_timeout);
    http::async_read_header(stream_, buffer_, *parser_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      self->on_header(ec);
    });
  }

  void on_header(beast::error_code ec) {
    slot_.stop_waiting();
    if (ec) return on_read_error(ec);
    const auto& h = parser_->get().base();
    started_ = Clock::now();
    version_ = h.version();
    if (auto refusal = framing_refusal(h)) return write_simple(400, std::move(*refusal), false);
    if (!may_be_served(path_of(h.target()), bearer_token(h))) {
      ++ctx_->metrics.reserve_refused;
      return write_simple(503, err_body(503, "too_many_connections",
                                        "the server is near its connection limit: only /healthz and "
                                        "requests with a valid token are served; retry later"),
                          false);
    }
    if (parser_->is_done()) return on_request();
    stream_.expires_after(ctx_->limits.read_timeout);
    http::async_read(stream_, buffer_, *parser_, [self = shared_from_this()](beast::error_code e, std::size_t) {
      if (e) return self->on_read_error(e);
      self->on_request();
    });
  }

  /// In the listener's reserve (its last slots) only /healthz and requests
  /// with a valid token are served, and no event stream (it would keep the
  /// slot for good).
  bool may_be_served(std::string_view path, const std::string& token) {
    const auto& l = ctx_->limits;
    if (ctx_->conns.open() <= l.max_connections - l.reserved_connections) return true;
    if (path == "/healthz") return true;
    if (path == "/api/v1/events") return false;
    return !token.empty() && !ctx_->router.check(token, Role::viewer);
  }

  void on_read_error(beast::error_code ec) {
    if (closed_) return;
    if (ec == http::error::end_of_stream || ec == beast::error::timeout ||
        ec == asio::error::connection_reset || ec == asio::error::operation_aborted) {
      return close();
    }
    if (ec == http::error::body_limit) {
      return write_simple(413, err_body(413, "body_too_large", "request body over the limit"), false);
    }
    if (ec == http::error::header_limit) {
      return write_simple(431, err_body(431, "headers_too_large", "request headers over the limit"), false);
    }
    write_simple(400, err_body(400, "bad_request", ec.message()), false);
  }

  void on_request() {
    auto& req = parser_->get();
    keep_alive_ = req.keep_alive();
    ApiRequest r;
    r.method = std::string(req.method_string());
    r.target = std::string(req.target());
    r.token = bearer_token(req.base());
    r.body = std::move(req.body());
    is_metrics_ = r.target == "/metrics";
    const std::string_view path = path_of(r.target);
    if (path == "/api/v1/events" && r.method == "GET") return start_sse(r.token);
    if ((r.method == "GET" || r.method == "HEAD") && ctx_->web && ctx_->web->enabled() &&
        is_static_path(path)) {
      return write_static(ctx_->web->get(r.target, req[http::field::if_none_match]), r.method == "HEAD");
    }
    ctx_->router.handle(r, [self = shared_from_this()](int status, std::string body) {
      asio::post(self->stream_.get_executor(), [self, status, body = std::move(body)]() mutable {
        self->write_simple(status, std::move(body), self->keep_alive_);
      });
    });
  }

  void write_simple(int status, std::string body, bool keep_alive) {
    ctx_->metrics.observe_status(status);
    if (started_ != Clock::time_point{}) {
      ctx_->metrics.observe_latency_us(static_cast<std::uint64_t>(
          std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - started_).count()));
    }
    auto res = std::make_shared<http::response<http::string_body>>(
        static_cast<http::status>(status), version_ ? version_ : 11);
    res->set(http::field::server, "icart-server");
    res->set(http::field::content_type,
             is_metrics_ && status == 200 ? "text/plain; version=0.0.4" : "application/json");
    if (status == 401) res->set(http::field::www_authenticate, "Bearer");
    res->keep_alive(keep_alive && !ctx_->stopping);
    res->body() = std::move(body);
    res->prepare_payload();
    stream_.expires_after(ctx_->limits.write_timeout);
    http::async_write(stream_, *res, [self = shared_from_this(), res](beast::error_code ec, std::size_t) {
      if (ec || !res->keep_alive()) return self->close();
      self->do_read();
    });
  }

  // ---- the dashboard's static files
  static bool is_static_path(std::string_view p) {
    return p != "/api" && p.substr(0, 5) != "/api/" && p != "/healthz" && p != "/metrics";
  }
  void write_static(StaticReply s, bool head) {
    ctx_->metrics.observe_status(s.status);
    auto res = std::make_shared<http::response<http::string_body>>(static_cast<http::status>(s.status),
                                                                   version_ ? version_ : 11);
    res->set(http::field::server, "icart-server");
    if (s.status != 304) res->set(http::field::content_type, s.content_type);
    res->set("X-Content-Type-Options", "nosniff");
    res->set("Referrer-Policy", "no-referrer");
    if (!s.etag.empty()) {
      res->set(http::field::etag, s.etag);
      // Names are not content-hashed: the browser keeps a copy but asks again
      // each time (304 when unchanged), so a new server version shows at once.
      res->set(http::field::cache_control, "no-cache");
    } else {
      res->set(http::field::cache_control, "no-store");
    }
    if (s.html) {
      res->set("Content-Security-Policy",
               "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
               "connect-src 'self'; object-src 'none'; base-uri 'none'; frame-ancestors 'none'");
      res->set("X-Frame-Options", "DENY");
    }
    res->keep_alive(keep_alive_ && !ctx_->stopping);
    const std::size_t n = s.body.size();
    if (!head) res->body() = std::move(s.body);
    if (s.status == 304) {
      res->prepare_payload();
    } else {
      res->content_length(n);
    }
    stream_.expires_after(ctx_->limits.write_timeout);
    http::async_write(stream_, *res, [self = shared_from_this(), res](beast::error_code ec, std::size_t) {
      if (ec || !res->keep_alive()) return self->close();
      self->do_read();
    });
  }

  // ---- Server-Sent Events
  void start_sse(const std::string& token) {
    if (auto bad = ctx_->router.check(token, Role::viewer)) {
      return write_simple(bad->first, std::move(bad->second), false);
    }
    switch (ctx_->sse->open(token)) {
      case SseTable::Admission::too_many:
        ++ctx_->metrics.sse_refused_total;
        return write_simple(503, err_body(503, "too_many_streams", "every event stream the server keeps is open; retry later"),
                            false);
      case SseTable::Admission::too_many_for_token:
        ++ctx_->metrics.sse_refused_token;
        return write_simple(429, err_body(429, "too_many_streams_for_token",
                                          "this token has as many event streams open as one token may"),
                            false);
      case SseTable::Admission::admitted: break;
    }
    sse_token_ = token;
    ctx_->metrics.observe_status(200);
    sse_ = true;
    ++ctx_->metrics.sse_clients;
    stream_.expires_never();
    queue_.push_back(std::make_shared<const std::string>(
        "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-cache\r\n"
        "Connection: close\r\nX-Accel-Buffering: no\r\n\r\nretry: 2000\n: connected\n\n"));
    std::weak_ptr<HttpSession> weak = shared_from_this();
    sub_ = ctx_->hub.subscribe([weak, ex = stream_.get_executor()](std::shared_ptr<const std::string> m) {
      asio::post(ex, [weak, m] {
        if (auto self = weak.lock()) self->sse_push(m);
      });
    });
    ping_ = std::make_unique<asio::steady_timer>(stream_.get_executor());
    arm_ping();
    sse_write();
    // Any read completion (data or EOF) from the client ends the stream.
    stream_.socket().async_wait(tcp::socket::wait_read, [self = shared_from_this()](beast::error_code) {
      self->close();
    });
  }
  void arm_ping() {
    ping_->expires_after(ctx_->limits.sse_ping);
    ping_->async_wait([self = shared_from_this()](beast::error_code ec) {
      if (ec || self->closed_) return;
      self->sse_push(std::make_shared<const std::string>(": ping\n\n"));
      self->arm_ping();
    });
  }
  void sse_push(std::shared_ptr<const std::string> m) {
    if (closed_) return;
    if (queue_.size() >= ctx_->limits.sse_queue) {
      spdlog::warn("SSE client too slow; closing");
      return close();
    }
    queue_.push_back(std::move(m));
    if (queue_.size() == 1) sse_write();
  }
  void sse_write() {
    if (queue_.empty() || closed_) return;
    auto m = queue_.front();
    asio::async_write(stream_.socket(), asio::buffer(*m), [self = shared_from_this(), m](beast::error_code ec, std::size_t) {
      if (ec) return self->close();
      self->queue_.pop_front();
      self->sse_write();
    });
  }

  void close() {
    if (closed_) return;
    closed_ = true;
    if (sub_) {
      ctx_->hub.unsubscribe(sub_);
      sub_ = 0;
    }
    if (ping_) ping_->cancel();
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
    stream_.socket().close(ec);
  }

  beast::tcp_stream stream_;
  std::shared_ptr<ListenerCtx> ctx_;
  ConnSlot slot_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  unsigned version_ = 11;
  bool keep_alive_ = true;
  bool is_metrics_ = false;
  Clock::time_point started_{};
  bool sse_ = false;
  std::string sse_token_;  ///< counted in the stream table while sse_
  bool closed_ = false;
  std::uint64_t sub_ = 0;
  std::deque<std::shared_ptr<const std::string>> queue_;
  std::unique_ptr<asio::steady_timer> ping_;
};

// ================================================================ line (NDJSON)

class LineSession : public Evictable, public std::enable_shared_from_this<LineSession> {
 public:
  LineSession(tcp::socket&& s, std::shared_ptr<ListenerCtx> ctx, std::string address)
      : stream_(std::move(s)), ctx_(ctx), slot_(ctx, std::move(address)), buf_(), dyn_(buf_, ctx->limits.body_limit) {}

  void run() {
    asio::dispatch(stream_.get_executor(), [self = shared_from_this()] { self->do_read(); });
  }
  void evict(std::uint64_t key) override {
    asio::post(stream_.get_executor(), [self = shared_from_this(), key] {
      if (self->slot_.take_eviction(key)) self->close();
    });
  }

 private:
  void do_read() {
    if (ctx_->stopping) return close();
    slot_.start_waiting(weak_from_this());
    stream_.expires_after(ctx_->limits.read_timeout);
    asio::async_read_until(stream_, dyn_, '\n', [self = shared_from_this()](beast::error_code ec, std::size_t n) {
      self->on_line(ec, n);
    });
  }
  void on_line(beast::error_code ec, std::size_t n) {
    slot_.stop_waiting();
    if (ec == asio::error::not_found) {  // line over the limit
      return reply("null", 413, err_body(413, "line_too_long", "request line over the limit"), true);
    }
    if (ec) return close();
    std::string line = buf_.substr(0, n - 1);
    buf_.erase(0, n);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) return do_read();
    ++ctx_->metrics.tcp_requests;
    auto q = api::decode_line_request(line);
    if (!q.ok()) return reply(api::line_request_id(line), q.error.status, api::encode(q.error), false);
    ApiRequest r{q.value->method, q.value->path, q.value->token, q.value->body};
    std::string path = r.target.substr(0, r.target.find('?'));
    ctx_->router.handle(r, [self = shared_from_this(), id = q.value->id_json](int status, std::string body) {
      asio::post(self->stream_.get_executor(), [self, id, status, body = std::move(body)]() mutable {
        self->reply(id, status, std::move(body), false);
      });
    });
  }
  void reply(const std::string& id, int status, std::string body, bool then_close) {
    std::string out;
    if (!body.empty() && (body[0] == '{' || body[0] == '[')) {
      out = api::encode_line_response({id, status, std::move(body)});
    } else {  // non-JSON bodies (metrics) travel as a JSON string
      nlohmann_fallback(out, id, status, body);
    }
    out.push_back('\n');
    auto msg = std::make_shared<std::string>(std::move(out));
    stream_.expires_after(ctx_->limits.write_timeout);
    asio::async_write(stream_, asio::buffer(*msg), [self = shared_from_this(), msg, then_close](beast::error_code ec, std::size_t) {
      if (ec || then_close) return self->close();
      self->do_read();
    });
  }
  static void nlohmann_fallback(std::string& out, const std::string& id, int status, const std::string& body) {
    std::string esc;
    for (char c : body) {
      if (c == '"' || c == '\\') {
        esc.push_back('\\');
        esc.push_back(c);
      } else if (c == '\n') {
        esc += "\\n";
      } else if (static_cast<unsigned char>(c) >= 0x20) {
        esc.push_back(c);
      }
    }
    out = "{\"id\":" + id + ",\"status\":" + std::to_string(status) + ",\"body\":\"" + esc + "\"}";
  }
  void close() {
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
    stream_.socket().close(ec);
  }

  beast::tcp_stream stream_;
  std::shared_ptr<ListenerCtx> ctx_;
  ConnSlot slot_;
  std::string buf_;
  asio::dynamic_string_buffer<char, std::char_traits<char>, std::allocator<char>> dyn_;
};

// ================================================================ robot gateway

namespace rp = api::robot;

class RobotSession : public RobotLink, public Evictable, public std::enable_shared_from_this<RobotSession> {
 public:
  RobotSession(tcp::socket&& s, std::shared_ptr<ListenerCtx> ctx, std::string address)
      : stream_(std::move(s)), ctx_(ctx), slot_(ctx, std::move(address)),
        handshake_deadline_(Clock::now() + ctx->limits.handshake_timeout) {}
  ~RobotSession() override = default;

  /// Until it has authenticated, a session may be evicted.
  void run() {
    asio::dispatch(stream_.get_executor(), [self = shared_from_this()] {
      self->slot_.start_waiting(self->weak_from_this());
      self->do_read();
    });
  }
  void evict(std::uint64_t key) override {
    asio::post(stream_.get_executor(), [self = shared_from_this(), key] {
      if (self->slot_.take_eviction(key)) self->end("evicted before authenticating: the robot port is full", false);
    });
  }

  void send(const rp::Message& m) override {
    auto frame = std::make_shared<std::string>(api::encode_frame(rp::encode(m)));
    asio::post(stream_.get_executor(), [self = shared_from_this(), frame] { self->enqueue(frame); });
  }
  void close(const std::string& reason) override {
    asio::post(stream_.get_executor(), [self = shared_from_this(), reason] { self->end(reason, false); });
  }

 private:
  enum class Phase { hello, auth, ready, closed };

  void do_read() {
    if (phase_ == Phase::closed) return;
    if (ctx_->stopping) return end("server shutting down", false);
    // One deadline for the whole handshake, however its bytes trickle in.
    if (phase_ == Phase::ready) stream_.expires_after(ctx_->limits.heartbeat_timeout);
    else stream_.expires_at(handshake_deadline_);
    stream_.async_read_some(asio::buffer(rbuf_), [self = shared_from_this()](beast::error_code ec, std::size_t n) {
      self->on_read(ec, n);
    });
  }

  void on_read(beast::error_code ec, std::size_t n) {
    if (phase_ == Phase::closed) return;
    if (ec == beast::error::timeout) {
      return end(phase_ == Phase::ready ? "missed heartbeats" : "authentication timed out",
                 phase_ == Phase::ready);
    }
    if (ec) return end(ec == asio::error::eof ? "disconnected" : ec.message(), false);
    decoder_.feed(rbuf_.data(), n);
    std::string payload;
    for (;;) {
      const auto st = decoder_.next(payload);
      if (st == api::FrameDecoder::Status::need_more) break;
      if (st != api::FrameDecoder::Status::frame) {
        return end("protocol error: " + std::string(api::to_string(st)), false);
      }
      auto m = rp::decode(payload);
      if (!m.ok()) return end("protocol error: " + m.error.field + ": " + m.error.message, false);
      if (!on_message(std::move(*m.value))) return;
    }
    do_read();
  }

  bool on_message(rp::Message m) {
    switch (phase_) {
      case Phase::hello: {
        auto* h = std::get_if<rp::Hello>(&m);
        if (!h) return end("expected hello", false), false;
        if (h->protocol_version != rp::kProtocolVersion) {
          enqueue_msg(rp::AuthResult{false, "unsupported protocol version", 0, 0});
          return end("unsupported protocol version", false), false;
        }
        id_ = h->robot_id;
        link_address_ = h->link_address;
        nonce_ = api::random_hex(32);
        phase_ = Phase::auth;
        enqueue_msg(rp::Challenge{nonce_});
        return true;
      }
      case Phase::auth: {
        auto* a = std::get_if<rp::AuthResponse>(&m);
        if (!a) return end("expected auth_response", false), false;
        std::optional<std::string> secret;
        try {
          secret = ctx_->store.robot_secret(id_);
        } catch (const std::exception& e) {
          spdlog::error("robot secret lookup: {}", e.what());
        }
        // The same answer whether the robot is unknown or the MAC is wrong.
        const std::string expected =
            secret ? rp::challenge_mac(*secret, id_, nonce_) : std::string(64, '0');
        if (!secret || !api::constant_time_equal(expected, a->mac)) {
          ++ctx_->metrics.robot_auth_failures;
          spdlog::warn("robot '{}' failed authentication", id_);
          enqueue_msg(rp::AuthResult{false, "authentication failed", 0, 0});
          end_after_write_ = true;
          phase_ = Phase::closed;
          return false;
        }
        phase_ = Phase::ready;
        slot_.stop_waiting();
        // The engine learns of this session before the robot can act on its
        // auth result: a robot that reconnects at once (a new session for the
        // same id) must reach the engine after this one, or the engine takes
        // the old session for the new one and closes the new one.
        online_ = true;
        ctx_->engine.robot_online(id_, link_address_, shared_from_this());
        enqueue_msg(rp::AuthResult{true, "", static_cast<int>(ctx_->limits.heartbeat_interval.count()),
                                   static_cast<int>(ctx_->limits.heartbeat_timeout.count())});
        spdlog::info("robot {} authenticated (link {})", id_, link_address_);
        return true;
      }
      case Phase::ready: {
        if (auto* h = std::get_if<rp::Heartbeat>(&m)) enqueue_msg(rp::HeartbeatAck{h->seq});
        const bool from_robot = std::holds_alternative<rp::Heartbeat>(m) ||
                                std::holds_alternative<rp::StateReport>(m) ||
                                std::holds_alternative<rp::StepProgress>(m) ||
                                std::holds_alternative<rp::StepCompleted>(m) ||
                                std::holds_alternative<rp::StepFailed>(m) ||
                                std::holds_alternative<rp::Stopped>(m) ||
                                std::holds_alternative<rp::Telemetry>(m);
        if (!from_robot) {
          return end("protocol error: unexpected " + std::string(rp::type_name(m)), false), false;
        }
        if (auto* t = std::get_if<rp::Telemetry>(&m)) {
          if (ctx_->telemetry) ctx_->telemetry->push(id_, std::move(*t));
          return true;
        }
        ctx_->engine.robot_message(id_, std::move(m), this);
        return true;
      }
      case Phase::closed: return false;
    }
    return false;
  }

  void enqueue_msg(const rp::Message& m) {
    enqueue(std::make_shared<std::string>(api::encode_frame(rp::encode(m))));
  }
  void enqueue(std::shared_ptr<std::string> frame) {
    if (closed_socket_) return;
    if (wq_.size() >= ctx_->limits.robot_write_queue) return end("robot too slow to read", false);
    wq_.push_back(std::move(frame));
    if (wq_.size() == 1) do_write();
  }
  void do_write() {
    auto f = wq_.front();
    asio::async_write(stream_.socket(), asio::buffer(*f), [self = shared_from_this(), f](beast::error_code ec, std::size_t) {
      if (ec) return self->end("write failed: " + ec.message(), false);
      self->wq_.pop_front();
      if (!self->wq_.empty()) return self->do_write();
      if (self->end_after_write_) self->end("authentication failed", false);
    });
  }
  void end(const std::string& reason, bool dead) {
    if (closed_socket_) return;
    closed_socket_ = true;
    phase_ = Phase::closed;
    if (online_) ctx_->engine.robot_offline(id_, reason, dead, this);
    online_ = false;
    beast::error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
    stream_.socket().close(ec);
  }

  beast::tcp_stream stream_;
  std::shared_ptr<ListenerCtx> ctx_;
  ConnSlot slot_;
  Clock::time_point handshake_deadline_;
  std::array<char, 8192> rbuf_{};
  api::FrameDecoder decoder_;
  Phase phase_ = Phase::hello;
  std::string id_, link_address_, nonce_;
  bool online_ = false;
  bool end_after_write_ = false;
  bool closed_socket_ = false;
  std::deque<std::shared_ptr<std::string>> wq_;
};

}  // namespace

ConnTable::Admission ConnTable::admit(const std::string& address) {
  std::weak_ptr<Evictable> victim;
  std::uint64_t victim_key = 0;
  {
    std::lock_guard lk(mu_);
    const auto it = by_address_.find(address);
    if (it != by_address_.end() && it->second >= per_address_) return Admission::over_address_limit;
    if (open_ >= max_) {
      if (waiting_.empty()) return Admission::full;
      const auto oldest = waiting_.begin();
      victim_key = oldest->first;
      victim = std::move(oldest->second);
      waiting_.erase(oldest);
    }
    ++by_address_[address];
    ++open_;
  }
  if (victim_key == 0) return Admission::admitted;
  // Outside the lock: the last reference may go here, and its slot's release
  // takes the lock.
  if (auto v = victim.lock()) v->evict(victim_key);
  return Admission::admitted_by_eviction;
}

void ConnTable::release(const std::string& address) {
  std::lock_guard lk(mu_);
  --open_;
  const auto it = by_address_.find(address);
  if (it != by_address_.end() && --it->second == 0) by_address_.erase(it);
}

std::uint64_t ConnTable::wait(std::weak_ptr<Evictable> connection) {
  std::lock_guard lk(mu_);
  const std::uint64_t key = next_key_++;
  waiting_.emplace(key, std::move(connection));
  return key;
}

void ConnTable::unwait(std::uint64_t key) {
  std::lock_guard lk(mu_);
  waiting_.erase(key);
}

std::size_t ConnTable::open() const {
  std::lock_guard lk(mu_);
  return open_;
}

SseTable::Admission SseTable::open(const std::string& token) {
  std::lock_guard lk(mu_);
  if (open_ >= max_) return Admission::too_many;
  auto& n = by_token_[token];
  if (n >= per_token_) return Admission::too_many_for_token;
  ++n;
  ++open_;
  return Admission::admitted;
}

void SseTable::close(const std::string& token) {
  std::lock_guard lk(mu_);
  --open_;
  const auto it = by_token_.find(token);
  if (it != by_token_.end() && --it->second == 0) by_token_.erase(it);
}

std::size_t raise_open_file_limit() {
  rlimit lim{};
  if (::getrlimit(RLIMIT_NOFILE, &lim) != 0) return 0;
  if (lim.rlim_cur < lim.rlim_max) {
    const rlimit raised{lim.rlim_max, lim.rlim_max};
    if (::setrlimit(RLIMIT_NOFILE, &raised) == 0) lim = raised;
  }
  return lim.rlim_cur == RLIM_INFINITY ? SIZE_MAX : static_cast<std::size_t>(lim.rlim_cur);
}

Listener::Listener(asio::io_context& io, Kind kind, const tcp::endpoint& ep,
                   std::shared_ptr<ListenerCtx> ctx)
    : io_(io), kind_(kind), acceptor_(asio::make_strand(io)), ctx_(std::move(ctx)),
      retry_(acceptor_.get_executor()) {
  acceptor_.open(ep.protocol());
  acceptor_.set_option(asio::socket_base::reuse_address(true));
  acceptor_.bind(ep);
  acceptor_.listen(asio::socket_base::max_listen_connections);
}

unsigned short Listener::port() const { return acceptor_.local_endpoint().port(); }

void Listener::start() { do_accept(); }

void Listener::stop() {
  asio::post(acceptor_.get_executor(), [this] {
    beast::error_code ec;
    acceptor_.close(ec);
    retry_.cancel();
  });
}

void Listener::do_accept() {
  acceptor_.async_accept(asio::make_strand(io_), [this](beast::error_code ec, tcp::socket s) {
    if (ec == asio::error::operation_aborted || !acceptor_.is_open()) return;
    if (ec) {
      // Out of file descriptors, most likely: wait for some to close rather
      // than spin on the failing accept.
      spdlog::warn("accept: {}", ec.message());
      retry_.expires_after(std::chrono::milliseconds(100));
      return retry_.async_wait([this](beast::error_code e) {
        if (!e && acceptor_.is_open()) do_accept();
      });
    }
    on_accept(std::move(s));
    do_accept();
  });
}

void Listener::on_accept(tcp::socket s) {
  beast::error_code ec;
  const auto peer = s.remote_endpoint(ec);
  if (ec) return;  // gone already
  s.set_option(tcp::no_delay(true), ec);
  std::string address = peer.address().to_string();
  auto& m = ctx_->metrics;
  const std::size_t i = ctx_->listener;
  switch (ctx_->conns.admit(address)) {
    case ConnTable::Admission::over_address_limit:
      ++m.conn_refused_address[i];
      return refuse(s, 429, "too_many_connections_from_address",
                    "this address has as many connections open as one address may");
    case ConnTable::Admission::full:
      ++m.conn_refused_full[i];
      return refuse(s, 503, "too_many_connections", "retry later");
    case ConnTable::Admission::admitted_by_eviction: ++m.conn_evicted[i]; break;
    case ConnTable::Admission::admitted: break;
  }
  ++m.conn_accepted[i];
  start_session(std::move(s), std::move(address));
}

/// A short answer where the protocol has one (HTTP), then close. Whatever
/// the client sent already is read first, so that the close is not a reset
/// that could destroy the answer before the client reads it.
void Listener::refuse(tcp::socket& s, int status, const char* code, const char* message) {
  beast::error_code ec;
  s.non_blocking(true, ec);
  if (kind_ == Kind::http) {
    ++ctx_->metrics.http_rejected_conn;
    const std::string body = err_body(status, code, message);
    const std::string text = "HTTP/1.1 " + std::to_string(status) +
                             (status == 429 ? " Too Many Requests" : " Service Unavailable") +
                             "\r\nContent-Type: application/json\r\nConnection: close\r\nContent-Length: " +
                             std::to_string(body.size()) + "\r\n\r\n" + body;
    s.write_some(asio::buffer(text), ec);
  }
  std::array<char, 4096> sink{};
  s.read_some(asio::buffer(sink), ec);
  s.shutdown(tcp::socket::shutdown_both, ec);
  s.close(ec);
}

void Listener::start_session(tcp::socket s, std::string address) {
  switch (kind_) {
    case Kind::http: return std::make_shared<HttpSession>(std::move(s), ctx_, std::move(address))->run();
    case Kind::line: return std::make_shared<LineSession>(std::move(s), ctx_, std::move(address))->run();
    case Kind::robots: return std::make_shared<RobotSession>(std::move(s), ctx_, std::move(address))->run();
  }
}

}  // namespace icart::server
