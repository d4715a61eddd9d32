#include "icart/launch/rest.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <nlohmann/json.hpp>
#include <thread>

namespace icart::launch {

using nlohmann::json;

namespace {

int connect_to(const std::string& host, int port, int timeout_ms) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  if (::inet_pton(AF_INET, host.c_str(), &a.sin_addr) != 1) {
    ::close(fd);
    return -1;
  }
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  int one = 1;
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  timeval tv{timeout_ms / 1000, (timeout_ms % 1000) * 1000};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
  return fd;
}

bool send_all(int fd, const std::string& s) {
  std::size_t off = 0;
  while (off < s.size()) {
    const ssize_t n = ::send(fd, s.data() + off, s.size() - off, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    off += static_cast<std::size_t>(n);
  }
  return true;
}

// Reads one response: headers, then Content-Length bytes (or until EOF).
HttpReply read_reply(int fd) {
  std::string in;
  char buf[16384];
  std::size_t hend = std::string::npos;
  std::size_t need = std::string::npos;
  for (;;) {
    if (hend == std::string::npos) {
      hend = in.find("\r\n\r\n");
      if (hend != std::string::npos) {
        std::string head = in.substr(0, hend);
        for (auto& c : head) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        const auto p = head.find("\r\ncontent-length:");
        if (p != std::string::npos) need = hend + 4 + std::stoul(head.substr(p + 17));
      }
    }
    if (need != std::string::npos && in.size() >= need) break;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    in.append(buf, static_cast<std::size_t>(n));
  }
  HttpReply r;
  if (hend == std::string::npos || in.size() < 12 || in.compare(0, 5, "HTTP/") != 0) return r;
  r.status = std::atoi(in.c_str() + 9);
  r.body = in.substr(hend + 4, need == std::string::npos ? std::string::npos : need - hend - 4);
  return r;
}

JobInfo job_from(const json& j) {
  JobInfo i;
  i.id = j.value("id", std::int64_t{0});
  i.kind = j.value("kind", "");
  i.plate = j.value("plate", "");
  i.state = j.value("state", "");
  i.reason = j.value("reason", "");
  i.bay = j.value("bay", "");
  i.slot = j.value("slot", "");
  i.leader = j.value("leader", "");
  i.follower = j.value("follower", "");
  if (j.contains("progress") && j["progress"].is_number()) i.progress = j["progress"].get<double>();
  return i;
}

Submitted submitted_from(const HttpReply& r) {
  Submitted s;
  s.status = r.status;
  s.body = r.body;
  if (r.status == 201) {
    s.job = parse_job(r.body);
  } else {
    const json j = json::parse(r.body, nullptr, false);
    if (j.is_object() && j.contains("error") && j["error"].is_object()) {
      s.error_code = j["error"].value("code", "");
      s.error_field = j["error"].value("field", "");
    }
  }
  return s;
}

}  // namespace

std::optional<JobInfo> parse_job(const std::string& text) {
  const json j = json::parse(text, nullptr, false);
  if (!j.is_object()) return std::nullopt;
  try {
    if (j.contains("job") && j["job"].is_object()) return job_from(j["job"]);
    if (j.contains("id")) return job_from(j);
  } catch (const json::exception&) {
  }
  return std::nullopt;
}

int job_state_rank(const std::string& s) {
  static const char* order[] = {"queued", "planning", "approaching", "docking", "lifting",
                                "transporting", "lowering", "returning", "done"};
  for (int i = 0; i < 9; ++i)
    if (s == order[i]) return i;
  if (s == "failed" || s == "cancelled") return 9;
  return -1;
}

RestClient::RestClient(std::string host, int port, std::string token, std::chrono::milliseconds timeout)
    : host_(std::move(host)), port_(port), token_(std::move(token)), timeout_(timeout) {}

HttpReply RestClient::raw(const std::string& bytes) const {
  const int fd = connect_to(host_, port_, static_cast<int>(timeout_.count()));
  HttpReply r;
  if (fd < 0) {
    r.error = std::string("connect: ") + std::strerror(errno);
    return r;
  }
  if (!send_all(fd, bytes)) {
    r.error = std::string("send: ") + std::strerror(errno);
  } else {
    errno = 0;
    r = read_reply(fd);
    if (r.status == 0) r.error = errno ? std::string("receive: ") + std::strerror(errno) : "closed without a complete response";
  }
  ::close(fd);
  return r;
}

HttpReply RestClient::request(const std::string& method, const std::string& target, const std::string& body,
                              const std::optional<std::string>& token) const {
  const std::string& tok = token ? *token : token_;
  std::string s = method + " " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n";
  if (!tok.empty() && tok != "-") s += "Authorization: Bearer " + tok + "\r\n";
  if (!body.empty() || method == "POST")
    s += "Content-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) + "\r\n";
  s += "\r\n" + body;
  return raw(s);
}

Submitted RestClient::submit(const std::string& body_json) const {
  return submitted_from(request("POST", "/api/v1/jobs", body_json));
}

Submitted RestClient::submit_park(const std::string& plate, double length_m, double width_m,
                                  const std::string& entry_bay, const std::string& slot, double mass_kg) const {
  json b{{"kind", "park"}, {"plate", plate}, {"car", {{"length_m", length_m}, {"width_m", width_m}}}, {"entry_bay", entry_bay}};
  if (mass_kg > 0) b["car"]["mass_kg"] = mass_kg;
  if (!slot.empty()) b["slot"] = slot;
  return submit(b.dump());
}

Submitted RestClient::submit_retrieve(const std::string& plate, const std::string& exit_bay) const {
  return submit(json{{"kind", "retrieve"}, {"plate", plate}, {"exit_bay", exit_bay}}.dump());
}

HttpReply RestClient::cancel(std::int64_t id) const {
  return request("POST", "/api/v1/jobs/" + std::to_string(id) + "/cancel", "{}");
}

std::optional<JobInfo> RestClient::job(std::int64_t id) const {
  const HttpReply r = request("GET", "/api/v1/jobs/" + std::to_string(id));
  if (r.status != 200) return std::nullopt;
  return parse_job(r.body);
}

std::vector<JobInfo> RestClient::jobs() const {
  std::vector<JobInfo> out;
  std::string cursor;
  for (int page = 0; page < 10000; ++page) {
    const HttpReply r = request("GET", "/api/v1/jobs?limit=200" + (cursor.empty() ? "" : "&cursor=" + cursor));
    if (r.status != 200) break;
    const json j = json::parse(r.body, nullptr, false);
    if (!j.is_object() || !j.contains("jobs")) break;
    for (const auto& x : j["jobs"]) out.push_back(job_from(x));
    if (!j.contains("next_cursor") || j["next_cursor"].is_null()) break;
    cursor = std::to_string(j["next_cursor"].get<std::int64_t>());
  }
  return out;
}

std::optional<JobInfo> RestClient::wait_state(std::int64_t id, const std::string& state,
                                              std::chrono::milliseconds timeout) const {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  const int want = job_state_rank(state);
  while (std::chrono::steady_clock::now() < deadline) {
    if (auto j = job(id)) {
      if (j->state == state || j->terminal() || (want >= 0 && job_state_rank(j->state) >= want)) return j;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return std::nullopt;
}

std::optional<JobInfo> RestClient::wait_job(std::int64_t id, std::chrono::milliseconds timeout) const {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (auto j = job(id); j && j->terminal()) return j;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return std::nullopt;
}

}  // namespace icart::launch
