#include "server/http_server.hpp"

#include <httplib.h>

#include <algorithm>
#include <array>
#include <charconv>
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

#include "analysis/discharge.hpp"
#include "io/json_text.hpp"
#include "io/scene_json.hpp"
#include "render/run_renders.hpp"
#include "run/probe.hpp"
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
  res.set_content(json_text(j), "application/json");
}

void send_error(Response& res, int status, const std::string& message) {
  send_json(res, status, {{"error", message}});
}

// Every error answer is sent whole: httplib cuts the body of a routed answer, and of one its
// error handler made, to the Range a request asked for, whatever the status (found by
// fuzz/fuzz_http: a 404 for /api/runs/BAD/snapshots.h5, and one for an unknown path, with
// "Range: bytes=0-99" sent the first 100 bytes of their JSON), so an error answer drops the
// request's ranges. The Request is httplib's own non-const object, handed to handlers as const.
void drop_ranges(const Request& req) { const_cast<Request&>(req).ranges.clear(); }

// Every handler answers its failures as JSON with the status they call for, whole.
httplib::Server::Handler guarded(httplib::Server::Handler h) {
  return [h = std::move(h)](const Request& req, Response& res) {
    const auto error = [&](int status, const std::string& message) {
      drop_ranges(req);
      send_error(res, status, message);
    };
    try {
      h(req, res);
      if (res.status >= 400) drop_ranges(req);  // an error the handler answered itself
    } catch (const ServiceError& e) {
      drop_ranges(req);
      json body = {{"error", e.what()}};
      if (e.detail.is_object()) body.update(e.detail);
      send_json(res, e.status, body);
    } catch (const SceneError& e) {
      error(400, e.what());
    } catch (const RenderInputError& e) {
      error(404, e.what());
    } catch (const ProbeNoFields& e) {
      error(404, e.what());
    } catch (const ProbeParameterError& e) {
      error(400, e.what());
    } catch (const json::exception& e) {
      // A request body of an unexpected shape that got past the checks.
      error(400, e.what());
    } catch (const std::exception& e) {
      std::cerr << "hopper serve: " << req.method << " " << req.path << ": " << e.what() << "\n";
      error(500, e.what());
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
    throw ServiceError(400, "t: must be a number (a discharge time), got " + quoted(v));
  }
  return t;
}

// ?from=BYTES: a byte offset into series.csv (0 when absent).
std::uint64_t offset_param(const Request& req) {
  if (!req.has_param("from")) return 0;
  const std::string v = req.get_param_value("from");
  std::uint64_t x = 0;
  const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), x);
  if (v.empty() || ec != std::errc() || end != v.data() + v.size()) {
    throw ServiceError(400, "from: must be a byte offset (a whole number >= 0, an earlier "
                            "answer's next), got " + quoted(v));
  }
  return x;
}

// A number or NaN as JSON (NaN as null).
json number_or_null(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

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

// Equal in a time that depends on the expected length only, not on where the first difference
// is: a client cannot find the token a character at a time.
bool same_secret(const std::string& given, const std::string& expected) {
  unsigned diff = given.size() == expected.size() ? 0u : 1u;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    const unsigned char g = i < given.size() ? static_cast<unsigned char>(given[i]) : 0;
    diff |= g ^ static_cast<unsigned char>(expected[i]);
  }
  return diff == 0;
}

const char* status_text(int status) {
  switch (status) {
    case 400: return "bad request";
    case 401: return "unauthorized";
    case 404: return "not found";
    case 405: return "method not allowed";
    case 413: return "request body too large";
    case 414: return "request URI too long";
    case 416: return "range not satisfiable";
    case 500: return "internal error";
    case 503: return "service unavailable";
    case 507: return "insufficient storage";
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
  std::future<RenderedFile> done = render.submit(run, what, kind, t);
  if (done.wait_for(std::chrono::duration<double>(opt.render_timeout)) !=
      std::future_status::ready) {
    throw ServiceError(503, "still rendering " + kind + " of run " + run->id + "; try again");
  }
  fs::path path;
  PlotFrame frame;
  try {
    RenderedFile made = done.get();  // rethrows RenderInputError: 404
    path = made.path;
    frame = made.frame;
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
  if (frame.width > 0) {
    // A field image's pixel map, for a click on it: pixel (column, row) from the top left is
    // at x = center_x + (column + 0.5 - width / 2) world_per_pixel, z = center_z + (height / 2
    // - row - 0.5) world_per_pixel; r = |x| (the image is mirrored about the axis).
    res.set_header("X-Hopper-Plot-Frame", json({{"width", frame.width},
                                                {"height", frame.height},
                                                {"x_min", frame.x_min},
                                                {"x_max", frame.x_max},
                                                {"z_min", frame.z_min},
                                                {"z_max", frame.z_max},
                                                {"center_x", frame.center_x},
                                                {"center_z", frame.center_z},
                                                {"world_per_pixel", frame.world_per_pixel}})
                                              .dump());
  }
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
    drop_ranges(req);
    std::string message = status_text(res.status);
    if (res.status == 404) message += ": " + req.method + " " + req.path;
    if (res.status == 413) {
      message += " (the limit is " + std::to_string(opt.max_body) + " bytes)";
    }
    send_json(res, res.status, {{"error", message}});
    return httplib::Server::HandlerResponse::Handled;
  }));
  http.set_exception_handler([](const Request& req, Response& res, std::exception_ptr ep) {
    drop_ranges(req);
    std::string what = "internal error";
    try {
      if (ep) std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {
    }
    send_error(res, 500, what);
  });

  // Who may use the service: with a token, every /api/ request carries it.
  if (!opt.token.empty()) {
    http.set_pre_routing_handler([this](const Request& req, Response& res) {
      if (req.path.rfind("/api/", 0) != 0 && req.path != "/api") {
        return httplib::Server::HandlerResponse::Unhandled;
      }
      if (same_secret(req.get_header_value("Authorization"), "Bearer " + opt.token)) {
        return httplib::Server::HandlerResponse::Unhandled;
      }
      res.set_header("WWW-Authenticate", "Bearer realm=\"hopper\"");
      drop_ranges(req);
      send_error(res, 401,
                 req.has_header("Authorization")
                     ? "the Authorization header does not carry this service's token"
                     : "this service needs its token: send \"Authorization: Bearer TOKEN\" "
                       "(the token hopper serve was given with --token or HOPPER_TOKEN)");
      return httplib::Server::HandlerResponse::Handled;
    });
  }

  http.Get("/api/health", guarded([this](const Request&, Response& res) {
             json h = {{"status", "ok"},
                       {"active", runs.active()},
                       {"queued", runs.queued()},
                       {"deleting", runs.deleting()},
                       {"max_concurrent", runs.options().max_concurrent}};
             if (const std::optional<std::uint64_t> free = runs.free_bytes()) {
               h["free_bytes"] = *free;
               h["disk_short"] = *free < runs.options().min_free_bytes;
             }
             send_json(res, 200, h);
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
              } catch (const json::exception& e) {  // parse_error, out_of_range (1e999)
                throw ServiceError(400, std::string("malformed JSON: ") + e.what());
              }
              const std::string id = runs.create(body);
              res.set_header("Location", "/api/runs/" + id);
              send_json(res, 201, {{"id", id}, {"url", "/api/runs/" + id}});
            }));

  // What a scene would cost, and whether POST /api/runs would take it (run/estimate.hpp).
  http.Post("/api/estimate", guarded([this](const Request& req, Response& res) {
              json body;
              try {
                body = json::parse(req.body);
              } catch (const json::parse_error& e) {
                throw ServiceError(400, std::string("malformed JSON: ") + e.what());
              }
              send_json(res, 200, runs.estimate(body));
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

  // The fields at the grid point nearest (r, z) in every stored frame (run/probe.hpp).
  http.Get(R"(/api/runs/([^/]+)/probe)", guarded([this](const Request& req, Response& res) {
             std::shared_ptr<Run> run = runs.get(req.matches[1]);
             double at[2] = {0, 0};
             const char* names[2] = {"r", "z"};
             for (int k = 0; k < 2; ++k) {
               if (!req.has_param(names[k])) {
                 throw ProbeParameterError(names[k], "required (a number [d]: ?r=R&z=Z)");
               }
               at[k] = parse_probe_coordinate(names[k], req.get_param_value(names[k]));
             }
             std::shared_lock<std::shared_mutex> files(run->files_mutex);
             if (run->deleted) throw ServiceError(404, "run " + run->id + " was deleted");
             send_json(res, 200, probe_run(run->dir, at[0], at[1]));
           }));

  // series.csv as JSON columns from a byte offset on: a poller asks for what is new only
  // (?from= the last answer's next). ?columns=a,b: only those.
  http.Get(R"(/api/runs/([^/]+)/series)", guarded([this](const Request& req, Response& res) {
             std::shared_ptr<Run> run = runs.get(req.matches[1]);
             const std::uint64_t from = offset_param(req);
             std::shared_lock<std::shared_mutex> files(run->files_mutex);
             if (run->deleted) throw ServiceError(404, "run " + run->id + " was deleted");
             const fs::path path = fs::path(run->dir) / "series.csv";
             if (!fs::exists(path)) throw ServiceError(404, "no series.csv (yet)");
             SeriesChunk c;
             try {
               c = read_series_chunk(path.string(), from);
             } catch (const std::invalid_argument& e) {
               throw ServiceError(400, e.what());
             }
             std::vector<std::string> wanted = c.columns;
             if (req.has_param("columns")) {
               wanted.clear();
               const std::string list = req.get_param_value("columns");
               for (std::size_t start = 0; start <= list.size();) {
                 const std::size_t comma = std::min(list.find(',', start), list.size());
                 const std::string name = list.substr(start, comma - start);
                 if (std::find(c.columns.begin(), c.columns.end(), name) == c.columns.end()) {
                   throw ServiceError(400, "columns: series.csv has no column " +
                                               quoted(name));
                 }
                 wanted.push_back(name);
                 start = comma + 1;
               }
             }
             json data = json::object();
             for (const std::string& name : wanted) {
               const auto k = static_cast<std::size_t>(
                   std::find(c.columns.begin(), c.columns.end(), name) - c.columns.begin());
               data[name] = c.data[k];
             }
             send_json(res, 200,
                       {{"columns", wanted},
                        {"from", c.from},
                        {"next", c.next},
                        {"rows", c.rows},
                        {"more", c.more},
                        {"data", data}});
           }));

  // The discharge rate fitted over 10-60 % discharged and Beverloo's prediction
  // (analysis/discharge.hpp, the one definition hopper sweep uses too), from the whole series.
  http.Get(R"(/api/runs/([^/]+)/discharge)", guarded([this](const Request& req, Response& res) {
             std::shared_ptr<Run> run = runs.get(req.matches[1]);
             const RunStatus st = run->status();
             std::shared_lock<std::shared_mutex> files(run->files_mutex);
             if (run->deleted) throw ServiceError(404, "run " + run->id + " was deleted");
             const fs::path path = fs::path(run->dir) / "series.csv";
             if (!fs::exists(path)) throw ServiceError(404, "no series.csv (yet)");
             const Scene scene = read_run_scene(run->dir);
             const std::vector<SeriesRow> rows = read_series(path.string());
             std::vector<DischargePoint> points;
             points.reserve(rows.size());
             for (const SeriesRow& r : rows) {
               points.push_back({r.time, static_cast<double>(r.discharged)});
             }
             const double initial =
                 rows.empty() ? 0.0
                              : static_cast<double>(rows.front().particles +
                                                    rows.front().discharged);
             double bulk = NAN;
             if (st.extra.contains("packing")) {
               bulk = st.extra["packing"].value("bulk_density", static_cast<double>(NAN));
             }
             const DischargeSummary d = summarize_discharge(scene, points, initial, bulk);
             // The stage that opens the orifice (the discharge clock's start).
             int opening = -1;
             for (std::size_t k = 0; k < scene.stages.size(); ++k) {
               if (scene.stages[k].open_orifice) {
                 opening = static_cast<int>(k);
                 break;
               }
             }
             double opened_at = NAN;
             for (const SeriesRow& r : rows) {
               if (opening >= 0 && r.stage >= opening) {
                 opened_at = r.time - r.discharge_time;
                 break;
               }
             }
             json fit = {{"reached", d.fit.reached},
                         {"rate", number_or_null(d.fit.rate)},
                         {"from", DischargeSummary::kFrom},
                         {"to", DischargeSummary::kTo},
                         {"points", d.fit.points}};
             if (d.fit.reached) {
               fit["t_begin"] = d.fit.t_begin;
               fit["t_end"] = d.fit.t_end;
               fit["mean_time"] = d.fit.mean_time;
               fit["mean_discharged"] = d.fit.mean_discharged;
             }
             json beverloo = {{"rate", number_or_null(d.beverloo)},
                              {"C", DischargeSummary::kC},
                              {"k", DischargeSummary::kK},
                              {"bulk_density", number_or_null(bulk)}};
             if (scene.hopper) beverloo["orifice_diameter"] = scene.hopper->orifice_diameter;
             if (d.sizes) {
               beverloo["mean_diameter"] = d.sizes->mean_diameter;
               beverloo["mean_mass"] = d.sizes->mean_mass;
             }
             send_json(res, 200,
                       {{"initial", initial},
                        {"rows", rows.size()},
                        {"opening_stage", opening},
                        {"opened_at", number_or_null(opened_at)},
                        {"gravity", scene.gravity},
                        {"fit", fit},
                        {"beverloo", beverloo}});
           }));

  http.Get(R"(/api/runs/([^/]+)/images/([^/]+)\.png)",
           guarded([this](const Request& req, Response& res) {
             const std::string kind = req.matches[2];
             runs.get(req.matches[1]);  // 404 for an unknown run before an unknown kind
             if (!is_image_kind(kind)) {
               std::string kinds;
               for (const std::string& k : image_kinds()) kinds += (kinds.empty() ? "" : ", ") + k;
               throw ServiceError(404, "no image kind " + quoted(kind) + " (kinds: " + kinds + ")");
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

  http.Get(R"(/|/index\.html|/app\.js|/plots\.js|/auth\.js|/style\.css|/vendor/uPlot\.iife\.min\.js|/vendor/uPlot\.min\.css)",
           guarded([this](const Request& req, Response& res) {
             std::optional<StaticFile> f = read_static_file(opt.web_dir, req.path);
             if (!f) {
               throw ServiceError(404, "the dashboard's " + req.path + " is missing from " +
                                           opt.web_dir +
                                           (req.path.rfind("/vendor/", 0) == 0
                                                ? " (install it: npm ci in web_static, as "
                                                  "scripts/setup.sh does)"
                                                : ""));
             }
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
  // Runs and render jobs are told first, so that the requests waiting on them (a stop, a
  // delete, an image) are answered at once and the HTTP pool can end.
  s.runs.begin_shutdown();
  s.render.request_stop();
  s.http.stop();
  if (s.listener.joinable()) s.listener.join();  // its pool's threads finish their requests
  s.runs.shutdown();
  s.render.stop();
}

RunManager& HttpServer::runs() { return impl_->runs; }

}  // namespace hopper::server
