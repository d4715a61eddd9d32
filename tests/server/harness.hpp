#pragma once
// Test harness: starts real icart-server processes on 127.0.0.1 with port 0
// and a temporary DB, and talks to them over plain sockets.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace icart::test {
namespace fs = std::filesystem;
using namespace std::chrono_literals;

inline std::string env_or(const char* name, const char* fallback) {
  const char* v = std::getenv(name);
  return v ? v : fallback;
}
/// The executables' directory: $ICART_BIN_DIR, else the test binary's own
/// directory (every executable of a build lands in the same bin/).
inline fs::path bin_dir() {
  if (const char* v = std::getenv("ICART_BIN_DIR")) return v;
  return fs::read_symlink("/proc/self/exe").parent_path();
}
inline fs::path source_dir() { return env_or("ICART_SOURCE_DIR", "."); }

struct TempDir {
  fs::path path;
  TempDir() {
    char tmpl[] = "/tmp/icart-server-test-XXXXXX";
    path = mkdtemp(tmpl);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

/// Runs a program to completion; returns (exit code, stdout).
inline std::pair<int, std::string> run(const std::vector<std::string>& args) {
  int fds[2];
  if (pipe(fds) != 0) throw std::runtime_error("pipe");
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(fds[1], 1);
    close(fds[0]);
    close(fds[1]);
    std::vector<char*> argv;
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  close(fds[1]);
  std::string out;
  char buf[4096];
  ssize_t n;
  while ((n = read(fds[0], buf, sizeof buf)) > 0) out.append(buf, static_cast<std::size_t>(n));
  close(fds[0]);
  int st = 0;
  waitpid(pid, &st, 0);
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, out};
}

inline std::string server_bin() { return (bin_dir() / "icart-server").string(); }
inline std::string demo_garage() { return (source_dir() / "garages" / "demo.json").string(); }

inline std::string make_token(const fs::path& db, const std::string& role) {
  auto [rc, out] = run({server_bin(), "token", "create", "--role", role, "--db", db.string()});
  if (rc != 0) throw std::runtime_error("token create failed");
  while (!out.empty() && (out.back() == '\n' || out.back() == '\r')) out.pop_back();
  return out;
}

class ServerProc {
 public:
  ServerProc(const fs::path& dir, std::vector<std::string> extra = {}) : dir_(dir) { start(extra); }
  ~ServerProc() { terminate(); }

  void start(const std::vector<std::string>& extra) {
    std::vector<std::string> args = {server_bin(), "--garage", demo_garage(), "--db", db().string(),
                                     "--http", "0", "--tcp", "0", "--robots", "0", "--log-level", "warn"};
    args.insert(args.end(), extra.begin(), extra.end());
    int fds[2];
    if (pipe(fds) != 0) throw std::runtime_error("pipe");
    pid_ = fork();
    if (pid_ == 0) {
      dup2(fds[1], 1);
      const int errfd = open((dir_ / "server.log").c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      dup2(errfd, 2);
      close(fds[0]);
      close(fds[1]);
      std::vector<char*> argv;
      for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
    close(fds[1]);
    out_ = fds[0];
    // Wait for "icart-server listening http=.. tcp=.. robots=..".
    std::string line;
    const auto deadline = std::chrono::steady_clock::now() + 30s;
    while (line.find('\n') == std::string::npos) {
      if (std::chrono::steady_clock::now() > deadline) throw std::runtime_error("server did not start");
      pollfd p{out_, POLLIN, 0};
      if (poll(&p, 1, 200) > 0) {
        char buf[512];
        const ssize_t n = read(out_, buf, sizeof buf);
        if (n <= 0) {
          std::string log;
          if (std::FILE* f = std::fopen((dir_ / "server.log").c_str(), "r")) {
            char b[4096];
            std::size_t k;
            while ((k = std::fread(b, 1, sizeof b, f)) > 0) log.append(b, k);
            std::fclose(f);
          }
          throw std::runtime_error("server exited at start: " + log);
        }
        line.append(buf, static_cast<std::size_t>(n));
      }
    }
    http_ = port_after(line, "http=");
    tcp_ = port_after(line, "tcp=");
    robots_ = port_after(line, "robots=");
  }

  static unsigned short port_after(const std::string& line, const std::string& key) {
    const auto p = line.find(key);
    if (p == std::string::npos) throw std::runtime_error("bad start line: " + line);
    return static_cast<unsigned short>(std::stoi(line.substr(p + key.size())));
  }

  /// SIGTERM and wait; returns the exit code (-1 if it had to be killed).
  int terminate() {
    if (pid_ <= 0) return 0;
    ::kill(pid_, SIGTERM);
    int code = wait_exit(10s);
    if (code == -2) {
      ::kill(pid_, SIGKILL);
      code = wait_exit(5s);
      code = -1;
    }
    cleanup();
    return code;
  }
  void kill9() {
    if (pid_ <= 0) return;
    ::kill(pid_, SIGKILL);
    wait_exit(5s);
    cleanup();
  }
  fs::path db() const { return dir_ / "garage.db"; }
  unsigned short http() const { return http_; }
  unsigned short tcp() const { return tcp_; }
  unsigned short robots() const { return robots_; }
  pid_t pid() const { return pid_; }

 private:
  int wait_exit(std::chrono::milliseconds limit) {
    const auto deadline = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < deadline) {
      int st = 0;
      const pid_t r = waitpid(pid_, &st, WNOHANG);
      if (r == pid_) return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
      std::this_thread::sleep_for(20ms);
    }
    return -2;
  }
  void cleanup() {
    if (out_ >= 0) close(out_);
    out_ = -1;
    pid_ = -1;
  }
  fs::path dir_;
  pid_t pid_ = -1;
  int out_ = -1;
  unsigned short http_ = 0, tcp_ = 0, robots_ = 0;
};

/// A blocking TCP connection to 127.0.0.1 with receive timeouts.
class Conn {
 public:
  explicit Conn(unsigned short port) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
      close(fd_);
      throw std::runtime_error("connect failed");
    }
    int one = 1;
    setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  }
  ~Conn() {
    if (fd_ >= 0) close(fd_);
  }
  Conn(const Conn&) = delete;
  Conn& operator=(const Conn&) = delete;

  bool send_all(const std::string& s) {
    std::size_t off = 0;
    while (off < s.size()) {
      const ssize_t n = ::send(fd_, s.data() + off, s.size() - off, MSG_NOSIGNAL);
      if (n <= 0) return false;
      off += static_cast<std::size_t>(n);
    }
    return true;
  }
  /// Reads what is available within `timeout`; "" and closed()=true on EOF.
  std::string read_some(std::chrono::milliseconds timeout) {
    pollfd p{fd_, POLLIN, 0};
    if (poll(&p, 1, static_cast<int>(timeout.count())) <= 0) return {};
    char buf[65536];
    const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
    if (n <= 0) {
      closed_ = true;
      return {};
    }
    return std::string(buf, static_cast<std::size_t>(n));
  }
  /// Accumulates into buffer() until pred(buffer) or timeout/EOF.
  template <class Pred>
  bool read_until(Pred pred, std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (!pred(buf_)) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0 || closed_) return false;
      buf_ += read_some(left);
    }
    return true;
  }
  std::string& buffer() { return buf_; }
  bool closed() const { return closed_; }
  int fd() const { return fd_; }

 private:
  int fd_ = -1;
  bool closed_ = false;
  std::string buf_;
};

struct HttpResponse {
  int status = 0;
  std::map<std::string, std::string> headers;  // lower-case names
  std::string body;
};

/// Reads one HTTP response (Content-Length framing) from the connection.
inline std::optional<HttpResponse> read_response(Conn& c, std::chrono::milliseconds timeout = 10s) {
  if (!c.read_until([](const std::string& b) { return b.find("\r\n\r\n") != std::string::npos; }, timeout)) {
    return std::nullopt;
  }
  std::string& b = c.buffer();
  const std::size_t hend = b.find("\r\n\r\n");
  HttpResponse r;
  const std::string head = b.substr(0, hend);
  r.status = std::stoi(head.substr(9, 3));
  std::size_t pos = head.find("\r\n");
  while (pos != std::string::npos && pos < head.size()) {
    const std::size_t next = head.find("\r\n", pos + 2);
    const std::string line = head.substr(pos + 2, next == std::string::npos ? std::string::npos : next - pos - 2);
    const std::size_t colon = line.find(':');
    if (colon != std::string::npos) {
      std::string k = line.substr(0, colon);
      for (auto& ch : k) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
      std::string v = line.substr(colon + 1);
      while (!v.empty() && v.front() == ' ') v.erase(0, 1);
      r.headers[k] = v;
    }
    pos = next;
  }
  const std::size_t len = r.headers.count("content-length") ? std::stoul(r.headers["content-length"]) : 0;
  if (!c.read_until([&](const std::string& x) { return x.size() >= hend + 4 + len; }, timeout)) {
    return std::nullopt;
  }
  r.body = b.substr(hend + 4, len);
  b.erase(0, hend + 4 + len);
  return r;
}

inline std::string request_text(const std::string& method, const std::string& target,
                                const std::string& token, const std::string& body, bool keep_alive = true) {
  std::string s = method + " " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\n";
  if (!token.empty()) s += "Authorization: Bearer " + token + "\r\n";
  if (!keep_alive) s += "Connection: close\r\n";
  if (!body.empty() || method == "POST") {
    s += "Content-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) + "\r\n";
  }
  s += "\r\n" + body;
  return s;
}

/// One request on a fresh connection.
inline HttpResponse http(unsigned short port, const std::string& method, const std::string& target,
                         const std::string& token = "", const std::string& body = "") {
  Conn c(port);
  c.send_all(request_text(method, target, token, body, false));
  auto r = read_response(c);
  if (!r) throw std::runtime_error("no HTTP response for " + method + " " + target);
  return *r;
}

}  // namespace icart::test
