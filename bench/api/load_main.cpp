// icart-bench-api-load: HTTP load generator (its own process), Asio, one
// thread, N keep-alive connections each with one request in flight.
//   --mode submit: POST /api/v1/jobs with unique plates
//   --mode read:   GET /api/v1/jobs/{id} for ids in [--id-min, --id-max]
// Prints one JSON object: requests, ok, errors, per_s, p50_ms, p99_ms,
// max_ms, id_min, id_max (submit: the ids acknowledged with 201).
#include <CLI/CLI.hpp>
#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using Clock = std::chrono::steady_clock;

struct Shared {
  std::string mode, token, run_id;
  long long id_min = 1, id_max = 1;
  Clock::time_point stop_at;
  double rate = 0;  ///< requests/s over all connections; 0 = as fast as possible
  std::vector<std::uint32_t> lat_us;
  long long requests = 0, ok = 0, errors = 0;
  long long got_min = -1, got_max = -1;
};

class Worker : public std::enable_shared_from_this<Worker> {
 public:
  Worker(asio::io_context& io, Shared& s, int index, tcp::endpoint ep)
      : sock_(io), timer_(io), s_(s), index_(index), ep_(ep), rng_(static_cast<unsigned>(index) * 7919u + 1) {}

  void start() {
    sock_.async_connect(ep_, [self = shared_from_this()](beast::error_code ec) {
      if (ec) {
        ++self->s_.errors;
        return;
      }
      self->sock_.set_option(tcp::no_delay(true));
      if (self->s_.rate > 0) {
        // Paced: each connection sends every connections/rate seconds, phases spread.
        self->interval_ = std::chrono::nanoseconds(static_cast<long long>(1e9 * self->conns_ / self->s_.rate));
        std::uniform_int_distribution<long long> ph(0, self->interval_.count());
        self->planned_ = Clock::now() + std::chrono::nanoseconds(ph(self->rng_));
      }
      self->next();
    });
  }

 private:
  void next() {
    if (Clock::now() >= s_.stop_at) {
      beast::error_code ec;
      sock_.shutdown(tcp::socket::shutdown_both, ec);
      return;
    }
    if (s_.rate > 0) {
      const auto now = Clock::now();
      if (planned_ > now) {
        timer_.expires_at(planned_);
        timer_.async_wait([self = shared_from_this()](beast::error_code ec) {
          if (!ec) self->send();
        });
        return;
      }
    }
    send();
  }
  void send() {
    req_.clear();
    if (s_.mode == "submit") {
      const std::string body = R"({"kind":"park","plate":"B)" + s_.run_id + "-" + std::to_string(index_) + "-" +
                               std::to_string(seq_++) +
                               R"(","car":{"length_m":4.4,"width_m":1.8},"entry_bay":"IN1"})";
      req_ = "POST /api/v1/jobs HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer " + s_.token +
             "\r\nContent-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) +
             "\r\n\r\n" + body;
    } else {
      std::uniform_int_distribution<long long> d(s_.id_min, s_.id_max);
      req_ = "GET /api/v1/jobs/" + std::to_string(d(rng_)) +
             " HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer " + s_.token + "\r\n\r\n";
    }
    // Paced: latency counts from the planned send time, so a slow server
    // cannot hide its delay by slowing the generator (coordinated omission).
    t0_ = s_.rate > 0 ? planned_ : Clock::now();
    if (s_.rate > 0) planned_ += interval_;
    asio::async_write(sock_, asio::buffer(req_), [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) {
        ++self->s_.errors;
        return;
      }
      self->res_.emplace();
      http::async_read(self->sock_, self->buf_, *self->res_, [self](beast::error_code rec, std::size_t) {
        self->on_response(rec);
      });
    });
  }
  void on_response(beast::error_code ec) {
    if (ec) {
      ++s_.errors;
      return;
    }
    const auto us = std::chrono::duration_cast<std::chrono::microseconds>(Clock::now() - t0_).count();
    s_.lat_us.push_back(static_cast<std::uint32_t>(us));
    ++s_.requests;
    const auto& r = res_->get();
    const unsigned want = s_.mode == "submit" ? 201u : 200u;
    if (r.result_int() == want) {
      ++s_.ok;
      if (s_.mode == "submit") {
        // {"bay":...,"id":N,...}: cheap scan for the id.
        const auto& b = r.body();
        const auto p = b.find("\"id\":");
        if (p != std::string::npos) {
          const long long id = std::atoll(b.c_str() + p + 5);
          if (s_.got_min < 0 || id < s_.got_min) s_.got_min = id;
          if (id > s_.got_max) s_.got_max = id;
        }
      }
    } else {
      ++s_.errors;
    }
    next();
  }

  tcp::socket sock_;
  asio::steady_timer timer_;
  Shared& s_;
  int index_;
  tcp::endpoint ep_;
  std::mt19937_64 rng_;
  long long seq_ = 0;
  std::string req_;
  beast::flat_buffer buf_;
  std::optional<http::response_parser<http::string_body>> res_;
  Clock::time_point t0_;
  Clock::time_point planned_;
  std::chrono::nanoseconds interval_{0};

 public:
  int conns_ = 1;
};

int main(int argc, char** argv) {
  CLI::App app{"HTTP load generator for icart-bench-api"};
  Shared s;
  unsigned short port = 0;
  int connections = 128;
  double duration = 5.0;
  app.add_option("--port", port)->required();
  app.add_option("--token", s.token)->required();
  app.add_option("--mode", s.mode)->required()->check(CLI::IsMember({"submit", "read"}));
  app.add_option("--connections", connections)->capture_default_str();
  app.add_option("--duration", duration, "seconds")->capture_default_str();
  app.add_option("--id-min", s.id_min);
  app.add_option("--id-max", s.id_max);
  app.add_option("--run-id", s.run_id, "plate prefix, unique per run");
  app.add_option("--rate", s.rate, "offered requests/s in total (0: closed loop, as fast as possible)");
  CLI11_PARSE(app, argc, argv);

  asio::io_context io;
  const tcp::endpoint ep(asio::ip::make_address("127.0.0.1"), port);
  const auto t0 = Clock::now();
  s.stop_at = t0 + std::chrono::microseconds(static_cast<long long>(duration * 1e6));
  s.lat_us.reserve(1 << 20);
  std::vector<std::shared_ptr<Worker>> workers;
  for (int i = 0; i < connections; ++i) {
    workers.push_back(std::make_shared<Worker>(io, s, i, ep));
    workers.back()->conns_ = connections;
    workers.back()->start();
  }
  io.run();
  const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
  std::sort(s.lat_us.begin(), s.lat_us.end());
  auto pct = [&](double q) {
    if (s.lat_us.empty()) return 0.0;
    const auto i = static_cast<std::size_t>(q * static_cast<double>(s.lat_us.size() - 1));
    return s.lat_us[i] / 1000.0;
  };
  std::printf(
      "{\"mode\":\"%s\",\"rate\":%.0f,\"connections\":%d,\"seconds\":%.3f,\"requests\":%lld,\"ok\":%lld,\"errors\":%lld,"
      "\"per_s\":%.1f,\"p50_ms\":%.3f,\"p99_ms\":%.3f,\"max_ms\":%.3f,\"id_min\":%lld,\"id_max\":%lld}\n",
      s.mode.c_str(), s.rate, connections, secs, s.requests, s.ok, s.errors, static_cast<double>(s.ok) / secs, pct(0.5),
      pct(0.99), s.lat_us.empty() ? 0.0 : s.lat_us.back() / 1000.0, s.got_min, s.got_max);
  return 0;
}
