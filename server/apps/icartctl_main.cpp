// icartctl: command-line client of the iCART garage REST API.
//   icartctl [--server http://127.0.0.1:8080] [--token T | env ICART_TOKEN] COMMAND
//   submit park --plate P --length L --width W [--mass KG] --bay IN1 [--slot A01] [--watch]
//   submit retrieve --plate P --bay OUT1 [--watch]
//   list [--state S] [--plate P] [--limit N]     show ID     watch ID
//   cancel ID     slots     robots     garage
// Messages and exit codes: 0 success, 1 the server refused (its error is
// printed), 2 usage or connection error.
#include <CLI/CLI.hpp>
#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <optional>
#include <thread>

#include "icart/api/messages.hpp"

namespace {
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using namespace icart;

struct Target {
  std::string host = "127.0.0.1";
  std::string port = "8080";
};

Target parse_server(const std::string& url) {
  Target t;
  std::string s = url;
  if (s.rfind("http://", 0) == 0) s = s.substr(7);
  if (auto slash = s.find('/'); slash != std::string::npos) s = s.substr(0, slash);
  if (auto colon = s.rfind(':'); colon != std::string::npos) {
    t.host = s.substr(0, colon);
    t.port = s.substr(colon + 1);
  } else if (!s.empty()) {
    t.host = s;
  }
  return t;
}

struct Client {
  Target target;
  std::string token;

  std::pair<int, std::string> call(http::verb verb, const std::string& path, const std::string& body = "") const {
    asio::io_context io;
    tcp::resolver resolver(io);
    beast::tcp_stream stream(io);
    stream.expires_after(std::chrono::seconds(30));
    stream.connect(resolver.resolve(target.host, target.port));
    http::request<http::string_body> req{verb, path, 11};
    req.set(http::field::host, target.host);
    req.set(http::field::user_agent, "icartctl");
    if (!token.empty()) req.set(http::field::authorization, "Bearer " + token);
    if (!body.empty() || verb == http::verb::post) {
      req.set(http::field::content_type, "application/json");
      req.body() = body;
      req.prepare_payload();
    }
    http::write(stream, req);
    beast::flat_buffer buf;
    http::response<http::string_body> res;
    http::read(stream, buf, res);
    beast::error_code ec;
    stream.socket().shutdown(tcp::socket::shutdown_both, ec);
    return {res.result_int(), res.body()};
  }
};

int report_error(int status, const std::string& body) {
  auto e = api::decode_error(body);
  if (e.ok()) {
    std::cerr << "error " << status << " " << e.value->code;
    if (!e.value->field.empty()) std::cerr << " (" << e.value->field << ")";
    std::cerr << ": " << e.value->message << "\n";
  } else {
    std::cerr << "error " << status << ": " << body << "\n";
  }
  return 1;
}

std::string mass_text(const api::CarDims& c) {
  if (!(c.mass_kg > 0)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.0f kg", c.mass_kg);
  return b;
}

void print_job_line(const api::JobView& j) {
  std::printf("%6lld  %-8s %-12s %-13s %3.0f%%  bay %-5s slot %-5s %-7s %s%s\n", static_cast<long long>(j.id),
              std::string(api::to_string(j.kind)).c_str(), j.plate.c_str(),
              std::string(api::to_string(j.state)).c_str(), j.progress * 100, j.bay.c_str(),
              j.slot.empty() ? "-" : j.slot.c_str(), mass_text(j.car).c_str(),
              j.leader.empty() ? "" : ("robots " + j.leader + "+" + j.follower + " ").c_str(),
              j.reason.c_str());
}

void progress_bar(const api::JobView& j) {
  const int width = 30;
  const int filled = static_cast<int>(j.progress * width + 0.5);
  std::string bar(static_cast<std::size_t>(filled), '#');
  bar.resize(width, '.');
  std::printf("\rjob %lld [%s] %3.0f%% %-13s", static_cast<long long>(j.id), bar.c_str(), j.progress * 100,
              std::string(api::to_string(j.state)).c_str());
  std::fflush(stdout);
}

/// Follows a job until it ends, with a progress bar. Polls GET /jobs/{id}
/// twice a second (robust across reconnects and server restarts).
int watch(const Client& c, std::int64_t id) {
  for (;;) {
    std::pair<int, std::string> r;
    try {
      r = c.call(http::verb::get, "/api/v1/jobs/" + std::to_string(id));
    } catch (const std::exception& e) {
      std::printf("\rserver unreachable (%s); retrying...", e.what());
      std::fflush(stdout);
      std::this_thread::sleep_for(std::chrono::seconds(1));
      continue;
    }
    if (r.first != 200) return report_error(r.first, r.second);
    auto d = api::decode_job_detail(r.second);
    if (!d.ok()) return report_error(r.first, r.second);
    progress_bar(d.value->job);
    if (api::is_terminal(d.value->job.state)) {
      std::printf("\n");
      if (!d.value->job.reason.empty()) std::printf("reason: %s\n", d.value->job.reason.c_str());
      return d.value->job.state == api::JobState::done ? 0 : 1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"icartctl: client of the iCART garage server (REST)"};
  std::string server = "http://127.0.0.1:8080";
  std::string token;
  bool raw = false;
  app.add_option("--server", server, "server URL")->capture_default_str();
  app.add_option("--token", token, "bearer token (default: $ICART_TOKEN)");
  app.add_flag("--json", raw, "print the server's JSON");
  app.require_subcommand(1);

  auto* submit = app.add_subcommand("submit", "submit a job");
  submit->require_subcommand(1);
  auto* park = submit->add_subcommand("park", "park a car");
  std::string plate, bay, slot;
  double length = 0, width = 0, mass = 0;
  bool then_watch = false;
  park->add_option("--plate", plate)->required();
  park->add_option("--length", length, "car length (m)")->required();
  park->add_option("--width", width, "car width (m)")->required();
  park->add_option("--mass", mass, "car mass (kg, 500-3000; default: the server assumes it from the size)");
  park->add_option("--bay", bay, "entry bay")->required();
  park->add_option("--slot", slot, "slot (default: nearest free that fits)");
  park->add_flag("--watch", then_watch, "follow the job to its end");
  auto* retrieve = submit->add_subcommand("retrieve", "bring a car to an exit bay");
  retrieve->add_option("--plate", plate)->required();
  retrieve->add_option("--bay", bay, "exit bay")->required();
  retrieve->add_flag("--watch", then_watch, "follow the job to its end");

  auto* list = app.add_subcommand("list", "list jobs");
  std::string state, fplate;
  int limit = 50;
  std::int64_t cursor = 0;
  list->add_option("--state", state);
  list->add_option("--plate", fplate);
  list->add_option("--limit", limit)->capture_default_str();
  list->add_option("--cursor", cursor);
  std::int64_t id = 0;
  auto* show = app.add_subcommand("show", "a job and its history");
  show->add_option("id", id)->required();
  auto* watch_cmd = app.add_subcommand("watch", "follow a job with a progress bar");
  watch_cmd->add_option("id", id)->required();
  auto* cancel = app.add_subcommand("cancel", "cancel a job");
  cancel->add_option("id", id)->required();
  auto* slots = app.add_subcommand("slots", "slots and their state");
  auto* robots = app.add_subcommand("robots", "robots and their state");
  auto* garage = app.add_subcommand("garage", "the garage");
  CLI11_PARSE(app, argc, argv);

  if (token.empty()) {
    if (const char* t = std::getenv("ICART_TOKEN")) token = t;
  }
  Client c{parse_server(server), token};
  try {
    if (park->parsed() || retrieve->parsed()) {
      api::JobRequest q;
      q.kind = park->parsed() ? api::JobKind::park : api::JobKind::retrieve;
      q.plate = plate;
      q.bay = bay;
      q.car = {length, width, mass};
      if (!slot.empty()) q.slot = slot;
      auto [st, body] = c.call(http::verb::post, "/api/v1/jobs", api::encode(q));
      if (st != 201) return report_error(st, body);
      auto j = api::decode_job_view(body);
      if (raw) std::cout << body << "\n";
      else print_job_line(*j.value);
      return then_watch ? watch(c, j.value->id) : 0;
    }
    if (list->parsed()) {
      std::string path = "/api/v1/jobs?limit=" + std::to_string(limit);
      if (!state.empty()) path += "&state=" + state;
      if (!fplate.empty()) path += "&plate=" + fplate;
      if (cursor) path += "&cursor=" + std::to_string(cursor);
      auto [st, body] = c.call(http::verb::get, path);
      if (st != 200) return report_error(st, body);
      if (raw) {
        std::cout << body << "\n";
        return 0;
      }
      auto p = api::decode_job_page(body);
      for (const auto& j : p.value->jobs) print_job_line(j);
      if (p.value->next_cursor) std::printf("more: --cursor %lld\n", static_cast<long long>(*p.value->next_cursor));
      return 0;
    }
    if (show->parsed()) {
      auto [st, body] = c.call(http::verb::get, "/api/v1/jobs/" + std::to_string(id));
      if (st != 200) return report_error(st, body);
      if (raw) {
        std::cout << body << "\n";
        return 0;
      }
      auto d = api::decode_job_detail(body);
      print_job_line(d.value->job);
      for (const auto& e : d.value->events) {
        std::printf("   %lld  %-13s -> %-13s %s\n", static_cast<long long>(e.at_ms),
                    e.from ? std::string(api::to_string(*e.from)).c_str() : "-",
                    std::string(api::to_string(e.to)).c_str(), e.reason.c_str());
      }
      return 0;
    }
    if (watch_cmd->parsed()) return watch(c, id);
    if (cancel->parsed()) {
      auto [st, body] = c.call(http::verb::post, "/api/v1/jobs/" + std::to_string(id) + "/cancel");
      if (st != 200) return report_error(st, body);
      if (raw) std::cout << body << "\n";
      else print_job_line(*api::decode_job_view(body).value);
      return 0;
    }
    if (slots->parsed()) {
      auto [st, body] = c.call(http::verb::get, "/api/v1/slots");
      if (st != 200) return report_error(st, body);
      if (raw) {
        std::cout << body << "\n";
        return 0;
      }
      const auto parsed = api::decode_slots(body);
      if (!parsed.ok()) return report_error(st, body);
      for (const auto& s : *parsed.value) {
        std::printf("%-6s %-9s %-12s (%.1f, %.1f) %.1fx%.1f m\n", s.id.c_str(),
                    std::string(api::to_string(s.state)).c_str(), s.plate.c_str(), s.pose.x, s.pose.y,
                    s.length_m, s.width_m);
      }
      return 0;
    }
    if (robots->parsed()) {
      auto [st, body] = c.call(http::verb::get, "/api/v1/robots");
      if (st != 200) return report_error(st, body);
      if (raw) {
        std::cout << body << "\n";
        return 0;
      }
      const auto parsed = api::decode_robots(body);
      if (!parsed.ok()) return report_error(st, body);
      for (const auto& r : *parsed.value) {
        std::printf("%-5s %-8s (%.2f, %.2f, %.2f) job %lld %s\n", r.id.c_str(),
                    std::string(api::to_string(r.status)).c_str(), r.pose.x, r.pose.y, r.pose.theta,
                    static_cast<long long>(r.job_id), r.role.c_str());
      }
      return 0;
    }
    if (garage->parsed()) {
      auto [st, body] = c.call(http::verb::get, "/api/v1/garage");
      if (st != 200) return report_error(st, body);
      std::cout << body << "\n";
      return 0;
    }
  } catch (const std::exception& e) {
    std::cerr << "icartctl: cannot reach " << server << ": " << e.what() << "\n";
    return 2;
  }
  return 2;
}
