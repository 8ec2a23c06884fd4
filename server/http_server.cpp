#include "server/http_server.hpp"

#include <httplib.h>

#include <array>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <chrono>
#include <mutex>
#include <shared_mutex>
#include <thread>

#include "render/run_renders.hpp"
#include "server/render_worker.hpp"
#include "server/static_files.hpp"

namespace hopper::server {

namespace fs = std::filesystem;
using json = nlohmann::json;
using httplib::Request;
using httplib::Response;

namespace {

void send_json(Response& res, int status, const json& j) {
  res.status = status;
  res.set_content(j.dump(), "application/json");
}

void send_error(Response& res, int status, const std::string& message) {
  send_json(res, status, {{"error", message}});
}

// Every handler answers its failures as JSON with the status they call for.
httplib::Server::Handler guarded(httplib::Server::Handler h) {
  return [h = std::move(h)](const Request& req, Response& res) {
    try {
      h(req, res);
    } catch (const ServiceError& e) {
      send_error(res, e.status, e.what());
    } catch (const SceneError& e) {
      send_error(res, 400, e.what());
    } catch (const RenderInputError& e) {
      send_error(res, 404, e.what());
    } catch (const json::exception& e) {
      // A request body of an unexpected shape that got past the checks.
      send_error(res, 400, e.what());
    } catch (const std::exception& e) {
      std::cerr << "hopper serve: " << req.method << " " << req.path << ": " << e.what() << "\n";
      send_error(res, 500, e.what());
    }
  };
}

// ?t=T: a finite number, or nothing (the latest).
std::optional<double> time_param(const Request& req) {
  if (!req.has_param("t")) return std::nullopt;
  const std::string v = req.get_param_value("t");
  char* end = nullptr;
  const double t = std::strtod(v.c_str(), &end);
  if (v.empty() || end != v.c_str() + v.size() || !std::isfinite(t)) {
    throw ServiceError(400, "t: must be a number (a discharge time), got " + json(v).dump());
  }
  return t;
}

// Streams a file from an open descriptor, 64 KiB at a time: nothing big is held in memory, and
// the descriptor stays valid should the file be replaced or its run deleted meanwhile.
void serve_file(Response& res, const fs::path& path, const std::string& type,
                const std::string& disposition) {
  auto in = std::make_shared<std::ifstream>(path, std::ios::binary);
  if (!*in) throw ServiceError(404, "no file " + path.filename().string() + " (yet)");
  in->seekg(0, std::ios::end);
  const std::streamoff size = in->tellg();
  in->seekg(0);
  if (size < 0) throw ServiceError(500, "cannot read " + path.filename().string());
  if (!disposition.empty()) res.set_header("Content-Disposition", disposition);
  res.set_content_provider(
      static_cast<std::size_t>(size), type,
      [in](std::size_t offset, std::size_t length, httplib::DataSink& sink) {
        std::array<char, 65536> buf;
        in->clear();
        in->seekg(static_cast<std::streamoff>(offset));
        in->read(buf.data(), static_cast<std::streamsize>(std::min(length, buf.size())));
        const std::streamsize n = in->gcount();
        if (n <= 0) return false;  // the file shrank: end the response
        return sink.write(buf.data(), static_cast<std::size_t>(n));
      });
}

std::string attachment(const Run& run, const std::string& file) {
  return "attachment; filename=\"" + run.id + "-" + file + "\"";
}

// True when `path` lies inside `dir` (both made canonical): the last check before a file that
// another component named is served.
bool is_inside(const fs::path& path, const fs::path& dir) {
  std::error_code ec;
  const fs::path p = fs::weakly_canonical(path, ec);
  const fs::path d = fs::weakly_canonical(dir, ec);
  if (ec) return false;
  auto pi = p.begin();
  for (auto di = d.begin(); di != d.end(); ++di, ++pi) {
    if (pi == p.end() || *pi != *di) return false;
  }
  return true;
}

// httplib::Server with its listening socket in reach: Debian's build listens with a backlog of
// 5, and connections beyond it wait for a SYN retransmit (1 s) when many clients connect at once.
class Listener : public httplib::Server {
 public:
  void widen_backlog() {
    const socket_t fd = svr_sock_;
    if (fd != INVALID_SOCKET) ::listen(fd, SOMAXCONN);  // on a listening socket: a new backlog
  }
};

const char* status_text(int status) {
  switch (status) {
    case 400: return "bad request";
    case 404: return "not found";
    case 405: return "method not allowed";
    case 413: return "request body too large";
    case 414: return "request URI too long";
    case 416: return "range not satisfiable";
    case 500: return "internal error";
    case 503: return "service unavailable";
    default: return "request failed";
  }
}

}  // namespace

struct HttpServer::Impl {
  explicit Impl(ServerOptions o) : opt(std::move(o)), runs(opt.runs) {}

  ServerOptions opt;
  RunManager runs;
  RenderWorker render;
  Listener http;
  std::thread listener;
  int port = -1;
  std::mutex stop_m;
  bool stopped = false;

  void routes();
  void render_file(const Request& req, Response& res, RenderWorker::What what,
                   const std::string& kind, const std::string& content_type);
};

void HttpServer::Impl::render_file(const Request& req, Response& res, RenderWorker::What what,
                                   const std::string& kind, const std::string& content_type) {
  std::shared_ptr<Run> run = runs.get(req.matches[1]);
  const std::optional<double> t = time_param(req);
  std::future<std::string> done = render.submit(run, what, kind, t);
  if (done.wait_for(std::chrono::duration<double>(opt.render_timeout)) !=
      std::future_status::ready) {
    throw ServiceError(503, "still rendering " + kind + " of run " + run->id + "; try again");
  }
  fs::path path;
  try {
    path = done.get();  // rethrows RenderInputError: 404
  } catch (const RenderInputError&) {
    throw;
  } catch (const ServiceError&) {
    throw;
  } catch (const std::exception& e) {
    // As for /frames: a run that has just started may have files not yet readable.
    if (is_final(run->status().state)) throw;
    throw ServiceError(404, std::string("nothing to draw from yet: ") + e.what());
  }
  // The run may be deleted between the drawing and here: open the file under the files lock
  // (the open descriptor stays valid after that).
  std::shared_lock<std::shared_mutex> files(run->files_mutex);
  if (run->deleted) throw ServiceError(404, "run " + run->id + " was deleted");
  if (!is_inside(path, run->dir)) throw ServiceError(500, "a rendered file outside its run");
  res.set_header("X-Hopper-File", path.lexically_relative(run->dir).generic_string());
  serve_file(res, path, content_type,
             what == RenderWorker::What::Image
                 ? "inline; filename=\"" + run->id + "-" + path.filename().string() + "\""
                 : attachment(*run, path.filename().string()));
}

void HttpServer::Impl::routes() {
  http.set_payload_max_length(opt.max_body);
  const std::size_t threads = static_cast<std::size_t>(std::max(2, opt.http_threads));
  http.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  // Pollers keep their connection (httplib's default closes it after 5 requests, and every
  // reconnect risks its listen backlog of 5 under many clients).
  http.set_keep_alive_max_count(1000);

  // Answers that no handler made (no route, a body over the limit, a bad request line) as JSON.
  http.set_error_handler(httplib::Server::HandlerWithResponse([this](const Request& req,
                                                                      Response& res) {
    if (!res.body.empty() || res.content_length_ > 0) {
      return httplib::Server::HandlerResponse::Unhandled;
    }
    std::string message = status_text(res.status);
    if (res.status == 404) message += ": " + req.method + " " + req.path;
    if (res.status == 413) {
      message += " (the limit is " + std::to_string(opt.max_body) + " bytes)";
    }
    send_json(res, res.status, {{"error", message}});
    return httplib::Server::HandlerResponse::Handled;
  }));
  http.set_exception_handler([](const Request&, Response& res, std::exception_ptr ep) {
    std::string what = "internal error";
    try {
      if (ep) std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {
    }
    send_error(res, 500, what);
  });

  http.Get("/api/health", guarded([this](const Request&, Response& res) {
             send_json(res, 200,
                       {{"status", "ok"},
                        {"active", runs.active()},
                        {"queued", runs.queued()},
                        {"max_concurrent", runs.options().max_concurrent}});
           }));

  // SPEC.md's image kinds, in its order, and what each is drawn from.
  http.Get("/api/image_kinds", guarded([](const Request&, Response& res) {
             json kinds = json::array();
             for (const std::string& k : image_kinds()) {
               const char* from = is_particle_kind(k) ? "snapshots"
                                  : is_field_kind(k)  ? "fields"
                                                      : "settings";
               kinds.push_back({{"name", k}, {"drawn_from", from}});
             }
             send_json(res, 200, kinds);
           }));

  http.Get("/api/presets", guarded([this](const Request&, Response& res) {
             send_json(res, 200, runs.presets());
           }));

  http.Get("/api/runs", guarded([this](const Request&, Response& res) {
             send_json(res, 200, runs.list());
           }));

  http.Post("/api/runs", guarded([this](const Request& req, Response& res) {
              if (req.body.size() > opt.max_body) {
                throw ServiceError(413, "request body too large (the limit is " +
                                            std::to_string(opt.max_body) + " bytes)");
              }
              json body;
              try {
                body = json::parse(req.body);
              } catch (const json::parse_error& e) {
                throw ServiceError(400, std::string("malformed JSON: ") + e.what());
              }
              const std::string id = runs.create(body);
              res.set_header("Location", "/api/runs/" + id);
              send_json(res, 201, {{"id", id}, {"url", "/api/runs/" + id}});
            }));

  http.Get(R"(/api/runs/([^/]+))", guarded([this](const Request& req, Response& res) {
             send_json(res, 200, RunManager::status_json(*runs.get(req.matches[1])));
           }));

  http.Delete(R"(/api/runs/([^/]+))", guarded([this](const Request& req, Response& res) {
                runs.remove(req.matches[1]);
                res.status = 204;
              }));

  http.Post(R"(/api/runs/([^/]+)/(pause|resume|stop))",
            guarded([this](const Request& req, Response& res) {
              const std::string id = req.matches[1], action = req.matches[2];
              send_json(res, 200,
                        action == "pause"    ? runs.pause(id)
                        : action == "resume" ? runs.resume(id)
                                             : runs.stop(id));
            }));

  http.Get(R"(/api/runs/([^/]+)/frames)", guarded([this](const Request& req, Response& res) {
             std::shared_ptr<Run> run = runs.get(req.matches[1]);
             std::shared_lock<std::shared_mutex> files(run->files_mutex);
             if (run->deleted) throw ServiceError(404, "run " + run->id + " was deleted");
             RunFrames f;
             std::string note;
             try {
               f = list_run_frames(run->dir);
             } catch (const RenderInputError&) {
               throw;
             } catch (const std::exception& e) {
               // A run that has just started has a snapshots.h5 before its first snapshot is
               // complete; what is stored shows at the next poll. A run that ended has no
               // such excuse.
               if (is_final(run->status().state)) throw;
               note = e.what();
             }
             json images = json::object();
             for (const auto& kv : f.images) images[kv.first] = kv.second;
             json present = json::object();
             for (const char* name :
                  {"scene.json", "status.json", "series.csv", "snapshots.h5", "fields.h5"}) {
               std::error_code ec;
               const auto size = fs::file_size(fs::path(run->dir) / name, ec);
               if (!ec) present[name] = size;
             }
             json out = {{"id", run->id},
                         {"snapshots", f.snapshots},
                         {"fields", f.fields},
                         {"images", images},
                         {"image_kinds", image_kinds()},
                         {"files", present}};
             if (!note.empty()) out["note"] = note;
             send_json(res, 200, out);
           }));

  http.Get(R"(/api/runs/([^/]+)/images/([^/]+)\.png)",
           guarded([this](const Request& req, Response& res) {
             const std::string kind = req.matches[2];
             runs.get(req.matches[1]);  // 404 for an unknown run before an unknown kind
             if (!is_image_kind(kind)) {
               std::string kinds;
               for (const std::string& k : image_kinds()) kinds += (kinds.empty() ? "" : ", ") + k;
               throw ServiceError(404, "no image kind " + json(kind).dump() + " (kinds: " + kinds + ")");
             }
             render_file(req, res, RenderWorker::What::Image, kind, "image/png");
           }));

  http.Get(R"(/api/runs/([^/]+)/(particles|contacts|fields)\.vtu)",
           guarded([this](const Request& req, Response& res) {
             render_file(req, res, RenderWorker::What::Vtu, req.matches[2], "application/xml");
           }));

  http.Get(R"(/api/runs/([^/]+)/(snapshots\.h5|fields\.h5|series\.csv|scene\.json|status\.json))",
           guarded([this](const Request& req, Response& res) {
             std::shared_ptr<Run> run = runs.get(req.matches[1]);
             const std::string name = req.matches[2];
             const std::string ext = fs::path(name).extension().string();
             const std::string type = ext == ".h5"    ? "application/x-hdf5"
                                      : ext == ".csv" ? "text/csv"
                                                      : "application/json";
             std::shared_lock<std::shared_mutex> files(run->files_mutex);
             if (run->deleted) throw ServiceError(404, "run " + run->id + " was deleted");
             serve_file(res, fs::path(run->dir) / name, type,
                        ext == ".json" ? std::string() : attachment(*run, name));
           }));

  http.Get(R"(/|/index\.html|/app\.js|/style\.css)",
           guarded([this](const Request& req, Response& res) {
             std::optional<StaticFile> f = read_static_file(opt.web_dir, req.path);
             if (!f) throw ServiceError(404, "the dashboard's " + req.path + " is missing from " +
                                                 opt.web_dir);
             res.set_header("Cache-Control", "no-cache");
             res.set_content(f->content, f->content_type);
           }));
}

HttpServer::HttpServer(ServerOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {
  // A client that goes away mid-response must not end the process (send() on a closed socket).
  std::signal(SIGPIPE, SIG_IGN);
  impl_->routes();
}

HttpServer::~HttpServer() { stop(); }

int HttpServer::start() {
  Impl& s = *impl_;
  if (s.opt.port == 0) {
    s.port = s.http.bind_to_any_port(s.opt.host);
    if (s.port <= 0) throw std::runtime_error("cannot bind to any port on " + s.opt.host);
  } else {
    if (!s.http.bind_to_port(s.opt.host, s.opt.port)) {
      throw std::runtime_error("cannot listen on " + s.opt.host + ":" +
                               std::to_string(s.opt.port) + " (in use?)");
    }
    s.port = s.opt.port;
  }
  s.http.widen_backlog();
  s.listener = std::thread([&s] { s.http.listen_after_bind(); });
  // httplib's stop() does nothing until the listening loop has begun (it tests is_running), so
  // a stop right after start (a signal at once, a test) would leave the loop running and the
  // join in stop() waiting forever: return only once it listens.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (!s.http.is_running() && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return s.port;
}

int HttpServer::port() const { return impl_->port; }

void HttpServer::stop() {
  Impl& s = *impl_;
  std::lock_guard<std::mutex> lock(s.stop_m);
  if (s.stopped) return;
  s.stopped = true;
  s.http.stop();
  if (s.listener.joinable()) s.listener.join();  // its pool's threads finish their requests
  s.runs.shutdown();
  s.render.stop();
}

RunManager& HttpServer::runs() { return impl_->runs; }

}  // namespace hopper::server
