// `hopper serve` (SPEC.md "HTTP API"): the routes, their errors and the limits on what a client
// may ask. The only file that knows HTTP (cpp-httplib, kept out of this header).
//
// Every error is {"error": "..."} with its status: 400 malformed JSON or an invalid scene (the
// message names the key), 404 unknown run, file, image kind or route, 409 a control the state
// does not allow, 413 a body over max_body or a scene over max_particles, 429 / 503 run limits,
// 401 an /api/ request without the service's token (when it has one).
//
// Paths: a run id from a URL is checked against its pattern (server/run_id.hpp) before any
// file system use; a run's files are served only by fixed names from the run's own directory;
// the dashboard's files only from a fixed list (server/static_files.hpp). Big files are streamed
// from an open descriptor, so a client that goes away, or a delete of the run meanwhile, harms
// nothing else.
#pragma once

#include <cstddef>
#include <memory>
#include <string>

#include "server/run_manager.hpp"

namespace hopper::server {

struct ServerOptions {
  std::string host = "127.0.0.1";
  int port = 8080;      // 0: any free port (see port())
  std::string web_dir;  // the dashboard (web_static/)
  std::size_t max_body = 1 << 20;  // request body limit [bytes]
  int http_threads = 64;           // connections served at once (an idle keep-alive one holds
                                   // its thread for up to 5 s)
  double render_timeout = 300;     // a request waits this long for its image [s]
  // Non-empty: every /api/ request needs "Authorization: Bearer <token>", else 401 (compared in
  // time independent of the content; the dashboard's own files are served without it).
  std::string token;
  ManagerOptions runs;
};

class HttpServer {
 public:
  // Recovers the runs of the data directory (RunManager); does not bind yet.
  explicit HttpServer(ServerOptions options);
  ~HttpServer();  // stop()
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  // Binds and serves on a thread of its own; returns the port. Throws std::runtime_error when
  // the address cannot be bound.
  int start();
  int port() const;

  // Stops serving (requests being answered finish), then stops every run and joins its thread,
  // then the render worker: every file is flushed and closed when it returns. Idempotent.
  void stop();

  RunManager& runs();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hopper::server
