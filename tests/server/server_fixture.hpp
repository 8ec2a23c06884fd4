// The service in-process for a test: an HttpServer on a free loopback port with a fresh data
// directory, tiny scenes, an httplib client, and raw HTTP over a socket (for paths that must
// reach the server byte for byte).
#pragma once

// Eigen (through io/) before httplib.h: httplib pulls in <resolv.h>, whose `_res` macro breaks
// Eigen's headers.
#include "server/http_server.hpp"
// clang-format off
#include <httplib.h>
// clang-format on

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>

#include "tests/support/temp_dir.hpp"

namespace hopper::test {

using json = nlohmann::json;
using namespace std::chrono_literals;

// 150 spheres in a hopper of diameter 6: filled for 0.5, discharged for 1.5 (2,000 steps, well
// under a second), snapshots with contacts every 0.5, one fields frame, small images.
inline json tiny_scene(const std::string& name = "tiny") {
  return {{"name", name},
          {"hopper", {{"diameter", 6.0}, {"orifice_diameter", 3.0}, {"height", 20.0}}},
          {"particles", {{"fill", {{"count", 150}, {"initial_speed", 0.5}}}}},
          {"stages",
           {{{"name", "fill"}, {"duration", 0.5}},
            {{"name", "discharge"}, {"open_orifice", true}, {"duration", 1.5}}}},
          {"output", {{"snapshot_interval", 0.5}, {"contacts", true}}},
          {"averaging",
           {{"spatial_width", 1.0}, {"temporal_width", 0.0}, {"times", {1.0}},
            {"fields", {"density", "velocity"}}}},
          {"render", {{"times", json::array()}, {"width", 64}, {"height", 64}}}};
}

// A run that goes on far longer than any test (stopped or deleted by it).
inline json long_scene(const std::string& name = "long") {
  json s = tiny_scene(name);
  s["stages"] = {{{"name", "fill"}, {"duration", 1.0e4}}};
  s.erase("averaging");
  return s;
}

class TestServer {
 public:
  // Default limits small enough to test; `tweak` adjusts them before the server starts.
  template <class F>
  explicit TestServer(F tweak, const std::filesystem::path& data_dir = {}) {
    server::ServerOptions opt;
    opt.host = "127.0.0.1";
    opt.port = 0;
    opt.web_dir = std::string(HOPPER_SOURCE_DIR) + "/web_static";
    opt.max_body = 64 * 1024;
    opt.runs.data_dir = data_dir.empty() ? (dir_.path() / "runs").string() : data_dir.string();
    opt.runs.scenes_dir = std::string(HOPPER_SOURCE_DIR) + "/scenes";
    opt.runs.max_particles = 5000;
    opt.runs.threads = 1;
    opt.runs.status_period = 0.05;
    // Runs far longer than a test (long_scene) are let in: the cost limits are tested with
    // their defaults in test_limits.cpp.
    opt.runs.max_work_seconds = 0;
    opt.runs.max_output_bytes = 0;
    tweak(opt);
    data_dir_ = opt.runs.data_dir;
    server_ = std::make_unique<server::HttpServer>(opt);
    port_ = server_->start();
  }
  TestServer() : TestServer([](server::ServerOptions&) {}) {}
  ~TestServer() { stop(); }

  void stop() {
    if (server_) server_->stop();
  }

  int port() const { return port_; }
  const std::filesystem::path& data_dir() const { return data_dir_; }
  server::HttpServer& server() { return *server_; }

  std::unique_ptr<httplib::Client> client() const {
    auto c = std::make_unique<httplib::Client>("127.0.0.1", port_);
    c->set_connection_timeout(5);
    c->set_read_timeout(30);
    c->set_url_encode(false);
    return c;
  }

 private:
  TempDir dir_{"hopper_server"};
  std::filesystem::path data_dir_;
  std::unique_ptr<server::HttpServer> server_;
  int port_ = -1;
};

inline json body_json(const httplib::Result& r) {
  if (!r) return json();
  return json::parse(r->body, nullptr, false);
}

// POSTs a scene (or preset request); the id, or "" with a test failure.
inline std::string create_run(httplib::Client& c, const json& body) {
  auto r = c.Post("/api/runs", body.dump(), "application/json");
  if (!r || r->status != 201) {
    ADD_FAILURE() << "POST /api/runs: " << (r ? std::to_string(r->status) + " " + r->body
                                              : httplib::to_string(r.error()));
    return "";
  }
  return body_json(r).value("id", "");
}

inline json run_status(httplib::Client& c, const std::string& id) {
  return body_json(c.Get("/api/runs/" + id));
}

// Polls `f` every 10 ms for up to `limit`.
template <class F>
bool eventually(F f, std::chrono::milliseconds limit = 20s) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (f()) return true;
    std::this_thread::sleep_for(10ms);
  }
  return f();
}

inline bool wait_state(httplib::Client& c, const std::string& id, const std::string& state,
                       std::chrono::milliseconds limit = 30s) {
  return eventually([&] { return run_status(c, id).value("state", "") == state; }, limit);
}

// A connected socket to the server, or -1.
inline int connect_to(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return -1;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// Sends `request` as it is and reads the whole answer (the request should say
// "Connection: close").
inline std::string raw_http(int port, const std::string& request) {
  const int fd = connect_to(port);
  if (fd < 0) return "";
  timeval tv{10, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  ::send(fd, request.data(), request.size(), MSG_NOSIGNAL);
  std::string out;
  char buf[4096];
  for (;;) {
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  return out;
}

inline std::string raw_get(int port, const std::string& target) {
  return raw_http(port, "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
}

// The status code of a raw answer ("HTTP/1.1 404 Not Found" -> 404), or -1.
inline int raw_status(const std::string& answer) {
  if (answer.size() < 12 || answer.rfind("HTTP/1.", 0) != 0) return -1;
  return std::stoi(answer.substr(9, 3));
}

inline std::string raw_body(const std::string& answer) {
  const auto p = answer.find("\r\n\r\n");
  return p == std::string::npos ? std::string() : answer.substr(p + 4);
}

}  // namespace hopper::test
