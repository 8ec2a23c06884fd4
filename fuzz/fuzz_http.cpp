// libFuzzer target: the HTTP layer (server/http_server.cpp and what it calls: run ids, query
// parameters, scene bodies, the run manager) through a real `hopper serve` in this process on
// a loopback port, as a client would reach it.
//
// Input: line 1 the method (its first byte picks GET, POST, DELETE, PUT, HEAD or OPTIONS), line 2
// the request target (path and query, sent as given), then header lines up to an empty line,
// then the body. A request is made well-formed around them (Host, Content-Length, Connection:
// close) unless a header line gives its own.
//
// The contract checked: every request gets an HTTP answer; every error is JSON {"error"} with
// a 4xx status (or 503/507 for a full service); never a 500, which is what an unexpected
// exception in a handler answers. Crashes, hangs, leaks and undefined behaviour are findings
// too (built with ASan + UBSan). Runs the fuzzer makes are tiny (at most 60 particles, few
// stored) and a run id found in an answer is fed back into later paths through the dictionary.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "server/http_server.hpp"

namespace {

struct Service {
  std::filesystem::path dir;
  std::unique_ptr<hopper::server::HttpServer> server;
  int port = -1;

  Service() {
    dir = std::filesystem::temp_directory_path() / ("hopper_fuzz_http_" + std::to_string(getpid()));
    std::filesystem::remove_all(dir);
    hopper::server::ServerOptions opt;
    opt.host = "127.0.0.1";
    opt.port = 0;
    opt.web_dir = HOPPER_WEB_DIR;
    opt.max_body = 16 * 1024;
    opt.http_threads = 4;
    opt.render_timeout = 5;
    opt.runs.data_dir = (dir / "runs").string();
    opt.runs.scenes_dir = HOPPER_SCENES_DIR;
    opt.runs.max_particles = 60;
    opt.runs.max_runs = 8;
    opt.runs.max_queued = 2;
    opt.runs.threads = 1;
    opt.runs.status_period = 0.05;
    opt.runs.control_wait = 0.2;
    server = std::make_unique<hopper::server::HttpServer>(opt);
    port = server->start();
  }
  ~Service() {
    server->stop();
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

Service& service() {
  static Service s;
  return s;
}

// Mesa (OSMesa, under VTK) registers an exit handler of its own when a run first draws, after
// the service was made, so at exit it would run before the service's destructor and free
// what a run's render thread is still using (ASan: heap-use-after-free in OSMesa at exit). The
// service is stopped by a handler registered after every input instead, which exit runs first.
// (hopper serve and hopper run join their threads before they return from main.)
void stop_service() { service().server->stop(); }

std::string exchange(int port, const std::string& request) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return "";
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return "";
  }
  timeval tv{20, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  ::send(fd, request.data(), request.size(), MSG_NOSIGNAL);
  std::string out;
  char buf[8192];
  for (;;) {
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  return out;
}

std::string take_line(const std::string& s, std::size_t& at) {
  const std::size_t end = s.find('\n', at);
  std::string line = s.substr(at, end == std::string::npos ? std::string::npos : end - at);
  at = end == std::string::npos ? s.size() : end + 1;
  if (!line.empty() && line.back() == '\r') line.pop_back();
  return line;
}

bool is_json_error(const std::string& body) {
  const nlohmann::json j = nlohmann::json::parse(body, nullptr, false);
  return j.is_object() && j.contains("error") && j["error"].is_string();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 32 * 1024) return 0;
  Service& svc = service();
  std::atexit(stop_service);
  const std::string in(reinterpret_cast<const char*>(data), size);
  std::size_t at = 0;
  const std::string m = take_line(in, at);
  static const char* const kMethods[] = {"GET", "POST", "DELETE", "PUT", "HEAD", "OPTIONS"};
  const char* method = kMethods[(m.empty() ? 0 : static_cast<unsigned char>(m[0])) % 6];
  std::string target = take_line(in, at);
  // A request line cannot hold these; the fuzzer's bytes there would only test the parser's
  // refusal of a malformed line, which the raw tests do.
  for (char& c : target) {
    if (c == ' ' || c == '\r' || c == '\n' || c == '\0') c = '_';
  }
  if (target.empty() || target[0] != '/') target = "/" + target;
  std::string headers;
  bool has_length = false;
  while (at < in.size()) {
    const std::string h = take_line(in, at);
    if (h.empty()) break;
    if (h.find(':') == std::string::npos || h.find('\0') != std::string::npos) continue;
    const std::string lower = [&] {
      std::string l = h.substr(0, h.find(':'));
      for (char& c : l) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      return l;
    }();
    if (lower == "connection" || lower == "host" || lower == "transfer-encoding") continue;
    if (lower == "content-length") {
      has_length = true;
      continue;  // ours below: a wrong one would only leave the server waiting
    }
    headers += h + "\r\n";
  }
  (void)has_length;
  const std::string body = at < in.size() ? in.substr(at) : std::string();
  const std::string request = std::string(method) + " " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\n" +
                              headers + "Content-Length: " + std::to_string(body.size()) +
                              "\r\nConnection: close\r\n\r\n" + body;
  const std::string answer = exchange(svc.port, request);
  if (answer.rfind("HTTP/1.1 ", 0) != 0 || answer.size() < 12) {
    std::fprintf(stderr, "no HTTP answer to:\n%s\n", request.c_str());
    std::abort();
  }
  const int status = std::atoi(answer.c_str() + 9);
  const std::size_t split = answer.find("\r\n\r\n");
  const std::string answer_body = split == std::string::npos ? "" : answer.substr(split + 4);
  if (status >= 500 && status != 503 && status != 507) {
    std::fprintf(stderr, "status %d to:\n%s\nanswer:\n%s\n", status, request.c_str(), answer.c_str());
    std::abort();
  }
  // An error a handler made is JSON (HEAD answers have no body).
  if (status >= 400 && std::string(method) != "HEAD" && !answer_body.empty() &&
      !is_json_error(answer_body)) {
    std::fprintf(stderr, "status %d without a JSON error to:\n%s\nanswer:\n%s\n", status,
                 request.c_str(), answer.c_str());
    std::abort();
  }
  return 0;
}
