#include "server/run_manager.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string_view>
#include <system_error>

#include "io/json_text.hpp"
#include "run/disk_budget.hpp"
#include "run/run.hpp"
#include "run/replay.hpp"
#include "server/run_id.hpp"

namespace hopper::server {

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

// A file's modification time in seconds since 1970, or 0.
double mtime_seconds(const fs::path& p) {
  std::error_code ec;
  const auto t = fs::last_write_time(p, ec);
  if (ec) return 0;
  const auto sys = std::chrono::file_clock::to_sys(t);
  return std::chrono::duration<double>(sys.time_since_epoch()).count();
}

// Preset names are file stems; only these characters, so a name is never a path.
bool is_preset_name(const std::string& n) {
  if (n.empty() || n.size() > 64) return false;
  return std::all_of(n.begin(), n.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
           c == '-' || c == '_';
  });
}

// A service stores many runs; the averaging grid is the one setting whose memory is not
// bounded by the particle count (about 400 bytes a cell for every field).
constexpr double kMaxGridCells = 250000;

// A deleted run's directory is renamed to this prefix and its id before its files are removed.
constexpr std::string_view kDeletingPrefix = ".deleting-";

std::int64_t particle_count(const Scene& s) {
  return s.particles.kind == SourceKind::Fill ? s.particles.fill.count
                                               : static_cast<std::int64_t>(s.particles.list.size());
}

const char* particle_count_key(const Scene& s) {
  switch (s.particles.kind) {
    case SourceKind::Fill: return "particles.fill.count";
    case SourceKind::List: return "particles.list";
    case SourceKind::File: return "particles.file";
  }
  return "particles";
}

// Why a run is stopped, in its status (extra "stopped_by"), when a client did not stop it.
std::string stopped_by(const char* what, RunState was) {
  return std::string(what) + " (it was " + std::string(to_string(was)) + ")";
}
constexpr const char* kByRestart = "a restart of the service";
constexpr const char* kByShutdown = "a stop of the service";

// Stopped by a stop or a restart of the service, not by a client.
bool stopped_by_the_service(const RunStatus& st) {
  if (!st.extra.contains("stopped_by") || !st.extra["stopped_by"].is_string()) return false;
  const std::string by = st.extra["stopped_by"];
  return by.rfind(kByRestart, 0) == 0 || by.rfind(kByShutdown, 0) == 0;
}

}  // namespace

Run::Run(std::string id_, std::string name_, std::string dir_, RunStatus status, double created_)
    : id(std::move(id_)),
      name(std::move(name_)),
      dir(std::move(dir_)),
      created(created_),
      status_(std::move(status)) {}

Run::~Run() {
  // The manager joins every thread it started before dropping a run; this is the last guard.
  if (thread_.joinable()) {
    if (thread_.get_id() == std::this_thread::get_id()) {
      thread_.detach();
    } else {
      stop_ = true;
      thread_.join();
    }
  }
}

void Run::join() {
  std::lock_guard<std::mutex> lock(join_m_);
  if (thread_.joinable()) thread_.join();
}

RunStatus Run::status() const {
  std::lock_guard<std::mutex> lock(m_);
  return status_;
}

RunManager::RunManager(ManagerOptions options) : opt_(std::move(options)) {
  if (opt_.max_concurrent < 1) opt_.max_concurrent = 1;
  fs::create_directories(opt_.data_dir);
  recover();
  if (opt_.resume_interrupted) {
    // In order of creation, as they were queued.
    std::vector<std::shared_ptr<Run>> interrupted;
    for (const auto& kv : runs_) {
      const RunStatus st = kv.second->status();
      if (st.state == RunState::Stopped && stopped_by_the_service(st) &&
          resumable(*kv.second, st)) {
        interrupted.push_back(kv.second);
      }
    }
    std::stable_sort(interrupted.begin(), interrupted.end(),
                     [](const auto& a, const auto& b) { return a->created < b->created; });
    for (const auto& run : interrupted) {
      try {
        resume_stopped(run);
      } catch (const ServiceError&) {
        // the queue is full: the rest stay stopped and resumable
      }
    }
  }
}

RunManager::~RunManager() { shutdown(); }

void RunManager::recover() {
  std::error_code ec;
  std::vector<fs::path> doomed;
  for (const fs::directory_entry& e : fs::directory_iterator(opt_.data_dir, ec)) {
    const std::string id = e.path().filename().string();
    if (id.rfind(kDeletingPrefix, 0) == 0 && is_run_id(id.substr(kDeletingPrefix.size()))) {
      doomed.push_back(e.path());  // a delete the last service did not finish
      continue;
    }
    // Only directories this service made (by the shape of their name) and that hold a status.
    if (!is_run_id(id) || !e.is_directory(ec) || !fs::exists(e.path() / "status.json", ec)) {
      continue;
    }
    RunStatus st;
    try {
      st = read_status(e.path().string());
    } catch (const std::exception&) {
      continue;  // not a run directory we can describe; left alone
    }
    if (!is_final(st.state)) {
      st.extra["stopped_by"] = stopped_by(kByRestart, st.state);
      st.state = RunState::Stopped;
      try {
        write_status(e.path().string(), st);
      } catch (const std::exception&) {
        // listed as stopped even if the disk refuses the rewrite
      }
    }
    std::string name = id;
    try {
      name = read_run_scene(e.path().string()).name;
    } catch (const std::exception&) {
    }
    runs_[id] = std::make_shared<Run>(id, name, e.path().string(), st,
                                      mtime_seconds(e.path() / "scene.json"));
  }
  for (const fs::path& p : doomed) fs::remove_all(p, ec);
}

std::vector<std::string> RunManager::preset_names() const {
  std::vector<std::string> names;
  std::error_code ec;
  if (opt_.scenes_dir.empty()) return names;
  for (const fs::directory_entry& e : fs::directory_iterator(opt_.scenes_dir, ec)) {
    if (e.path().extension() != ".json") continue;
    const std::string stem = e.path().stem().string();
    if (is_preset_name(stem)) names.push_back(stem);
  }
  std::sort(names.begin(), names.end());
  return names;
}

json RunManager::presets() const {
  json out = json::array();
  for (const std::string& n : preset_names()) {
    try {
      const fs::path path = fs::path(opt_.scenes_dir) / (n + ".json");
      const json scene = read_json_file(path.string());
      ParseOptions settings_only;
      settings_only.read_particle_files = false;
      const Scene typed = parse_scene(scene, opt_.scenes_dir, settings_only).scene;
      out.push_back({{"name", n}, {"description", typed.description}, {"scene", scene}});
    } catch (const std::exception&) {
      // an unreadable preset is not offered
    }
  }
  return out;
}

LoadedScene RunManager::scene_from_body(const json& body) const {
  if (!body.is_object()) {
    throw ServiceError(400, "the body must be a JSON object: a scene, or "
                            "{\"preset\": NAME, \"set\": {KEY.PATH: VALUE}}");
  }
  json scene;
  std::string base_dir;
  std::optional<json> preset_file;  // the preset's own particles.file, which it may keep
  if (body.contains("preset")) {
    for (const auto& item : body.items()) {
      if (item.key() != "preset" && item.key() != "set") {
        throw ServiceError(400, item.key() + ": unknown key beside \"preset\" (allowed: preset, set)");
      }
    }
    if (!body["preset"].is_string()) throw ServiceError(400, "preset: must be a string");
    const std::string name = body["preset"];
    const std::vector<std::string> names = preset_names();
    if (!is_preset_name(name) || std::find(names.begin(), names.end(), name) == names.end()) {
      std::string known;
      for (const std::string& n : names) known += (known.empty() ? "" : ", ") + n;
      throw ServiceError(400, "preset: unknown preset " + quoted(name) + " (bundled: " +
                                  known + ")");
    }
    try {
      scene = read_json_file((fs::path(opt_.scenes_dir) / (name + ".json")).string());
    } catch (const std::exception& e) {
      throw ServiceError(500, std::string("preset ") + name + ": " + e.what());
    }
    base_dir = opt_.scenes_dir;
    if (scene.contains("particles") && scene["particles"].is_object() &&
        scene["particles"].contains("file")) {
      preset_file = scene["particles"]["file"];
    }
    if (body.contains("set")) {
      const json& sets = body["set"];
      if (!sets.is_object()) throw ServiceError(400, "set: must be an object {KEY.PATH: VALUE}");
      for (const auto& item : sets.items()) apply_set(scene, item.key() + "=" + item.value().dump());
    }
    scene["preset"] = name;
  } else {
    scene = body;
  }
  // A file path in a request would let a client make the service read any file it can.
  if (scene.contains("particles") && scene["particles"].is_object() &&
      scene["particles"].contains("file") && !scene["particles"]["file"].is_null() &&
      !(preset_file && *preset_file == scene["particles"]["file"])) {
    throw ServiceError(400, "particles.file: not accepted by the service (use particles.fill or "
                            "particles.list)");
  }
  LoadedScene loaded = parse_scene(scene, base_dir);  // SceneError names the key
  {
    // The grid's point count, from its extent (not built: a hostile spacing would make it huge).
    const FieldGrid& g = loaded.scene.averaging.grid;
    const double cells =
        (std::floor(g.r_max / g.spacing) + 1) * (std::floor((g.z_max - g.z_min) / g.spacing) + 1);
    if (cells > kMaxGridCells) {
      throw ServiceError(400, "averaging.grid.spacing: the grid would have " +
                                  std::to_string(static_cast<long long>(cells)) +
                                  " cells, more than the service's limit of " +
                                  std::to_string(static_cast<long long>(kMaxGridCells)));
    }
  }
  return loaded;
}

std::optional<std::uint64_t> RunManager::free_bytes() const {
  if (opt_.free_space) return opt_.free_space(opt_.data_dir);
  return hopper::free_bytes(opt_.data_dir);
}

json RunManager::limits_json() const {
  return {{"max_particles", opt_.max_particles},
          {"max_work_seconds", opt_.max_work_seconds},
          {"max_output_bytes", opt_.max_output_bytes},
          {"max_stop_latency_seconds", opt_.max_stop_latency},
          {"min_free_bytes", opt_.min_free_bytes}};
}

void RunManager::check_admission(const LoadedScene& loaded, const CostEstimate& e) const {
  const json detail = {{"estimate", to_json(e)}, {"limits", limits_json()}};
  const std::int64_t n = particle_count(loaded.scene);
  if (n > opt_.max_particles) {
    throw ServiceError(413,
                       std::string(particle_count_key(loaded.scene)) + ": " + std::to_string(n) +
                           " particles are more than this service's limit of " +
                           std::to_string(opt_.max_particles) + " (hopper serve --max-particles)",
                       detail);
  }
  const auto seconds = [](double x) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.4g s", x);
    return std::string(buf);
  };
  if (opt_.max_output_bytes > 0 &&
      !(e.bound.output_bytes <= static_cast<double>(opt_.max_output_bytes))) {
    throw ServiceError(413,
                       e.output_key + ": the run may write " + format_bytes(e.bound.output_bytes) +
                           " (mostly " + e.output_part + "; " +
                           format_bytes(e.expected.output_bytes) +
                           " expected), more than this service's limit of " +
                           format_bytes(static_cast<double>(opt_.max_output_bytes)) +
                           " per run (hopper serve --max-output-bytes)",
                       detail);
  }
  if (opt_.max_work_seconds > 0 && !(e.bound.total_s <= opt_.max_work_seconds)) {
    throw ServiceError(
        413,
        e.work_key + ": the scene may take " + seconds(e.bound.total_s) + " of compute on this " +
            "machine (mostly " + e.work_part + "; " + seconds(e.expected.total_s) +
            " expected), more than this service's limit of " + seconds(opt_.max_work_seconds) +
            " (hopper serve --max-work)",
        detail);
  }
  if (opt_.max_stop_latency > 0 && !(e.stop_latency_s <= opt_.max_stop_latency)) {
    const std::string& w = e.stop_latency_what;
    const std::string key = w.rfind("one image", 0) == 0          ? "render.width"
                            : w == "one fields frame write"       ? "averaging.grid.spacing"
                            : w == "one averaging probe"          ? "averaging.spatial_width"
                                                                  : particle_count_key(loaded.scene);
    throw ServiceError(413,
                       key + ": a stop of this run could take " + seconds(e.stop_latency_s) +
                           " to take effect (" + w + " does not look at the stop flag), more " +
                           "than this service's limit of " + seconds(opt_.max_stop_latency) +
                           " (hopper serve --max-stop-latency)",
                       detail);
  }
  if (opt_.min_free_bytes > 0) {
    const std::optional<std::uint64_t> free = free_bytes();
    if (free && *free < opt_.min_free_bytes) {
      throw ServiceError(507,
                         "disk space short: " + format_bytes(static_cast<double>(*free)) +
                             " free under the data directory, less than the margin of " +
                             format_bytes(static_cast<double>(opt_.min_free_bytes)) +
                             " this service keeps (hopper serve --min-free-bytes); delete runs "
                             "or free space first",
                         {{"free_bytes", *free}, {"limits", limits_json()}});
    }
  }
}

json RunManager::estimate(const json& body) const {
  const LoadedScene loaded = scene_from_body(body);
  const CostEstimate e = estimate_cost(loaded.scene, opt_.rates);
  json out = {{"estimate", to_json(e)},
              {"summary", describe(e)},
              {"limits", limits_json()},
              {"admitted", true}};
  try {
    check_admission(loaded, e);
  } catch (const ServiceError& refusal) {
    out["admitted"] = false;
    out["refused"] = {{"status", refusal.status}, {"error", refusal.what()}};
  }
  if (const std::optional<std::uint64_t> free = free_bytes()) out["free_bytes"] = *free;
  return out;
}

std::string RunManager::create(const json& body) {
  LoadedScene loaded = scene_from_body(body);
  check_admission(loaded, estimate_cost(loaded.scene, opt_.rates));
  std::lock_guard<std::mutex> lock(m_);
  reap_ended();
  if (shutting_down_) throw ServiceError(503, "the service is shutting down");
  if (static_cast<int>(runs_.size()) >= opt_.max_runs) {
    throw ServiceError(429, "the data directory holds " + std::to_string(runs_.size()) +
                                " runs, the limit (hopper serve --max-runs); delete some first");
  }
  if (active_ >= opt_.max_concurrent && static_cast<int>(queue_.size()) >= opt_.max_queued) {
    throw ServiceError(503, std::to_string(queue_.size()) + " runs are already waiting (the " +
                                "limit, hopper serve --max-queued); try again later");
  }
  std::string id;
  std::error_code ec;
  do {
    id = new_run_id();
  } while (runs_.count(id) != 0 || fs::exists(fs::path(opt_.data_dir) / id, ec));
  const fs::path dir = fs::path(opt_.data_dir) / id;
  RunStatus st;  // state "queued"
  st.stage = loaded.scene.stages.empty() ? std::string() : loaded.scene.stages.front().name;
  st.particles = particle_count(loaded.scene);
  try {
    fs::create_directories(dir);
    write_json_file((dir / "scene.json").string(), loaded.resolved);
    write_status(dir.string(), st);
  } catch (const std::exception& e) {
    fs::remove_all(dir, ec);
    throw ServiceError(500, std::string("cannot create the run directory: ") + e.what());
  }
  // Strictly after the previous run, so the order of creation is kept within a clock tick.
  last_created_ = std::max(now_seconds(), std::nextafter(last_created_, 1e300));
  auto run = std::make_shared<Run>(id, loaded.scene.name, dir.string(), st, last_created_);
  run->scene_ = std::move(loaded);
  runs_[id] = run;
  queue_.push_back(run);
  schedule();
  return id;
}

void RunManager::schedule() {
  while (!shutting_down_ && active_ < opt_.max_concurrent && !queue_.empty()) {
    std::shared_ptr<Run> run = queue_.front();
    queue_.pop_front();
    ++active_;
    {
      // "running" from here on, so pause and stop act on it while it sets up.
      std::lock_guard<std::mutex> rl(run->m_);
      run->status_.state = RunState::Running;
    }
    run->thread_ = std::thread([this, run] { execute(run); });
  }
}

void RunManager::execute(const std::shared_ptr<Run>& run) {
  RunOptions opt;
  opt.out_dir = run->dir;
  opt.threads = opt_.threads;
  opt.status_period = opt_.status_period;
  opt.stop = &run->stop_;
  opt.pause = &run->pause_;
  opt.discard = &run->discard_;
  opt.disk.max_output_bytes = opt_.max_output_bytes;
  opt.disk.min_free_bytes = opt_.min_free_bytes;
  opt.disk.free_space = opt_.free_space;
  Run* r = run.get();
  opt.on_status = [r](const RunStatus& s) {
    std::lock_guard<std::mutex> lock(r->m_);
    r->status_ = s;
    r->changed_.notify_all();
  };
  RunStatus final_status;
  bool resume = false;
  {
    std::lock_guard<std::mutex> lock(m_);
    resume = run->resume_;
    run->resume_ = false;
  }
  try {
    final_status = resume ? resume_run(opt) : run_scene(*run->scene_, opt);
  } catch (const std::exception& e) {
    // A scene that parses but cannot be set up (a fill that does not fit), or a disk error.
    final_status = run->status();
    final_status.state = RunState::Failed;
    final_status.error = e.what();
    const auto* f = dynamic_cast<const Failure*>(&e);
    final_status.failure = f ? f->kind : FailureKind::InputOutput;
    try {
      write_status(run->dir, final_status);
    } catch (const std::exception&) {
    }
  }
  bool by_service = false;
  {
    std::lock_guard<std::mutex> lock(m_);
    by_service = run->stopped_by_service_;
  }
  if (by_service && final_status.state == RunState::Stopped) {
    // Not a client's stop: the next service lists it as interrupted (hopper serve --resume).
    final_status.extra["stopped_by"] = stopped_by(kByShutdown, RunState::Running);
    try {
      write_status(run->dir, final_status);
    } catch (const std::exception&) {
    }
  }
  {
    std::lock_guard<std::mutex> lock(run->m_);
    run->status_ = final_status;
    run->scene_.reset();
    run->changed_.notify_all();
  }
  // Deleted meanwhile: the directory goes now, after any render job on it (remove() sets
  // discard_ under the manager's mutex while ended_ is false, so one of the two removes it).
  bool discard = false;
  {
    std::lock_guard<std::mutex> lock(m_);
    discard = run->discard_.load();
    if (!discard) run->ended_ = true;
  }
  if (discard) {
    std::error_code ec;
    {
      std::unique_lock<std::shared_mutex> files(run->files_mutex);
      run->deleted = true;
      ec = remove_run_dir(*run);
    }
    if (ec) std::fprintf(stderr, "hopper serve: cannot remove %s: %s\n", run->dir.c_str(),
                         ec.message().c_str());
    std::lock_guard<std::mutex> lock(run->m_);
    run->removed_ = true;
    run->changed_.notify_all();
  }
  std::lock_guard<std::mutex> lock(m_);
  run->ended_ = true;
  --active_;
  schedule();
}

void RunManager::reap_ended() {
  for (auto it = deleting_.begin(); it != deleting_.end();) {
    if ((*it)->ended_) {
      (*it)->join();
      it = deleting_.erase(it);
    } else {
      ++it;
    }
  }
}

std::shared_ptr<Run> RunManager::find(const std::string& id) const {
  if (!is_run_id(id)) return nullptr;
  std::lock_guard<std::mutex> lock(m_);
  auto it = runs_.find(id);
  return it == runs_.end() ? nullptr : it->second;
}

std::shared_ptr<Run> RunManager::get(const std::string& id) const {
  std::shared_ptr<Run> run = find(id);
  if (!run) throw ServiceError(404, "no run " + quoted(id));
  return run;
}

bool RunManager::resumable(const Run& run, const RunStatus& st) {
  std::error_code ec;
  // A run that failed at a write (the disk full, a file held open by another program) goes on
  // from its last checkpoint once that is mended; a numerical failure would only fail again.
  if (st.state == RunState::Failed) {
    return st.failure == FailureKind::InputOutput && fs::exists(checkpoint_path(run.dir), ec);
  }
  if (st.state != RunState::Stopped) return false;
  if (fs::exists(checkpoint_path(run.dir), ec)) return true;
  // Stopped in the queue (or by a restart before its first step): nothing was written but
  // scene.json and status.json, so starting it is its continuation.
  return st.step == 0 && !fs::exists(fs::path(run.dir) / "series.csv", ec);
}

json RunManager::status_json(const Run& run) {
  const RunStatus st = run.status();
  json j = to_json(st);
  j["id"] = run.id;
  j["name"] = run.name;
  j["created"] = run.created;
  if (st.state == RunState::Stopped || st.state == RunState::Failed) {
    j["resumable"] = resumable(run, st);
  }
  return j;
}

json RunManager::list() const {
  std::vector<std::shared_ptr<Run>> runs;
  {
    std::lock_guard<std::mutex> lock(m_);
    for (const auto& kv : runs_) runs.push_back(kv.second);
  }
  std::stable_sort(runs.begin(), runs.end(), [](const auto& a, const auto& b) {
    return a->created > b->created;
  });
  json out = json::array();
  for (auto it = runs.begin(); it != runs.end(); ++it) {  // newest first
    const RunStatus s = (*it)->status();
    json j = {{"id", (*it)->id},       {"name", (*it)->name}, {"created", (*it)->created},
              {"state", to_string(s.state)}, {"stage", s.stage},
              {"progress", s.progress}, {"time", s.time},
              {"discharge_time", s.discharge_time}, {"step", s.step},
              {"particles", s.particles}, {"discharged", s.discharged},
              {"wall_seconds", s.wall_seconds}, {"particle_steps_per_s", s.particle_steps_per_s}};
    if (!s.error.empty()) j["error"] = s.error;
    if (s.state == RunState::Stopped || s.state == RunState::Failed) {
      j["resumable"] = resumable(**it, s);
    }
    out.push_back(std::move(j));
  }
  return out;
}

json RunManager::wait_for(Run& run, bool (*done)(RunState state)) {
  std::unique_lock<std::mutex> lock(run.m_);
  run.changed_.wait_for(lock, std::chrono::duration<double>(opt_.control_wait),
                        [&] { return done(run.status_.state); });
  lock.unlock();
  return status_json(run);
}

json RunManager::pause(const std::string& id) {
  std::shared_ptr<Run> run = get(id);
  {
    std::lock_guard<std::mutex> lock(run->m_);
    if (run->status_.state != RunState::Running) {
      throw ServiceError(409, "run " + id + " is " + std::string(to_string(run->status_.state)) +
                                  "; only a running run can be paused");
    }
    run->pause_ = true;
  }
  return wait_for(*run, [](RunState s) { return s != RunState::Running; });
}

json RunManager::resume(const std::string& id) {
  std::shared_ptr<Run> run = get(id);
  {
    std::lock_guard<std::mutex> lock(run->m_);
    const RunState state = run->status_.state;
    if (state != RunState::Paused && state != RunState::Stopped && state != RunState::Failed) {
      throw ServiceError(409, "run " + id + " is " + std::string(to_string(state)) +
                                  "; only a paused or stopped run can be resumed");
    }
    if (state == RunState::Paused) run->pause_ = false;
  }
  if (run->status().state != RunState::Paused) {
    resume_stopped(run);
    return wait_for(*run, [](RunState s) { return s != RunState::Queued; });
  }
  return wait_for(*run, [](RunState s) { return s != RunState::Paused; });
}

// A stopped run queued again: from its checkpoint, or from its scene if it never started.
json RunManager::resume_stopped(const std::shared_ptr<Run>& run) {
  const RunStatus st = run->status();
  if (st.state == RunState::Failed && !resumable(*run, st)) {
    throw ServiceError(409, "run " + run->id + " failed" +
                                (st.failure == FailureKind::InputOutput
                                     ? std::string(" before its first checkpoint")
                                     : " (" + std::string(failure_name(st.failure.value_or(FailureKind::InputOutput))) +
                                           "): resuming it would fail the same way") +
                                "; start the scene again");
  }
  if (!resumable(*run, st)) {
    throw ServiceError(409, "run " + run->id + " is stopped and has no checkpoint to resume "
                            "from (it was stopped before its first one: start the scene again)");
  }
  // Its last simulation has ended (the state says stopped); its thread may still be returning.
  run->join();
  std::optional<LoadedScene> scene;
  std::error_code ec;
  const bool from_checkpoint = fs::exists(checkpoint_path(run->dir), ec);
  if (!from_checkpoint) {
    try {
      scene = parse_scene(read_json_file((fs::path(run->dir) / "scene.json").string()), run->dir);
    } catch (const std::exception& e) {
      throw ServiceError(409, "run " + run->id + " cannot be started again: " + e.what());
    }
  }
  std::lock_guard<std::mutex> lock(m_);
  if (shutting_down_) throw ServiceError(503, "the service is shutting down");
  if (runs_.count(run->id) == 0) throw ServiceError(404, "no run " + quoted(run->id));
  if (active_ >= opt_.max_concurrent && static_cast<int>(queue_.size()) >= opt_.max_queued) {
    throw ServiceError(503, std::to_string(queue_.size()) + " runs are already waiting (the " +
                                "limit, hopper serve --max-queued); try again later");
  }
  {
    std::lock_guard<std::mutex> rl(run->m_);
    // Another resume got here first.
    if ((run->status_.state != RunState::Stopped && run->status_.state != RunState::Failed) ||
        run->thread_.joinable()) {
      throw ServiceError(409, "run " + run->id + " is " +
                                  std::string(to_string(run->status_.state)) +
                                  "; only a paused or stopped run can be resumed");
    }
    run->stop_ = false;
    run->pause_ = false;
    run->resume_ = from_checkpoint;
    run->stopped_by_service_ = false;
    run->ended_ = false;  // guarded by m_, held here: its thread is about to work again
    run->scene_ = std::move(scene);
    run->status_.state = RunState::Queued;
    run->status_.extra.erase("stopped_by");
    run->status_.error.clear();
    run->status_.failure.reset();
    run->changed_.notify_all();
  }
  queue_.push_back(run);
  schedule();
  return status_json(*run);
}

json RunManager::stop(const std::string& id) {
  std::shared_ptr<Run> run = get(id);
  bool stopped_in_queue = false;
  {
    std::lock_guard<std::mutex> lock(m_);
    auto q = std::find(queue_.begin(), queue_.end(), run);
    if (q != queue_.end()) {  // never started: stopped at once
      queue_.erase(q);
      std::lock_guard<std::mutex> rl(run->m_);
      run->status_.state = RunState::Stopped;
      run->scene_.reset();
      try {
        write_status(run->dir, run->status_);
      } catch (const std::exception&) {
      }
      run->changed_.notify_all();
      stopped_in_queue = true;
    }
  }
  if (stopped_in_queue) return status_json(*run);
  {
    std::lock_guard<std::mutex> lock(run->m_);
    if (!is_active(run->status_.state)) {
      throw ServiceError(409, "run " + id + " is " + std::string(to_string(run->status_.state)) +
                                  "; it cannot be stopped");
    }
    run->stop_ = true;
  }
  return wait_for(*run, [](RunState s) { return is_final(s); });
}

void RunManager::remove(const std::string& id) {
  std::shared_ptr<Run> run = get(id);
  bool by_its_thread = false;
  {
    std::lock_guard<std::mutex> lock(m_);
    if (runs_.erase(id) == 0) throw ServiceError(404, "no run " + quoted(id));
    auto q = std::find(queue_.begin(), queue_.end(), run);
    if (q != queue_.end()) queue_.erase(q);
    reap_ended();
    if (run->thread_.joinable() && !run->ended_) {
      // Its thread is still at work: stopped without a checkpoint, it removes the directory.
      run->discard_ = true;
      run->stop_ = true;
      run->pause_ = false;
      deleting_.push_back(run);
      by_its_thread = true;
    }
  }
  if (by_its_thread) {
    std::unique_lock<std::mutex> lock(run->m_);
    run->changed_.wait_for(lock, std::chrono::duration<double>(opt_.delete_wait),
                           [&] { return run->removed_; });
    return;
  }
  run->join();  // a thread that has ended (or none)
  std::unique_lock<std::shared_mutex> files(run->files_mutex);
  run->deleted = true;
  const std::error_code ec = remove_run_dir(*run);
  if (ec) throw ServiceError(500, "cannot remove " + run->dir + ": " + ec.message());
}

// Out of the list's way first, in one rename: a service killed while the files are removed
// leaves a .deleting- directory, which the next one removes, never half a run.
std::error_code RunManager::remove_run_dir(const Run& run) const {
  std::error_code ec;
  fs::path doomed = fs::path(opt_.data_dir) / (std::string(kDeletingPrefix) + run.id);
  fs::rename(run.dir, doomed, ec);
  if (ec) doomed = run.dir;
  ec.clear();
  fs::remove_all(doomed, ec);
  return ec;
}

void RunManager::begin_shutdown() {
  std::lock_guard<std::mutex> lock(m_);
  shutting_down_ = true;
  for (const auto& kv : runs_) kv.second->stop_ = true;
  for (const auto& run : deleting_) run->stop_ = true;
}

void RunManager::shutdown() {
  std::vector<std::shared_ptr<Run>> runs;
  {
    std::lock_guard<std::mutex> lock(m_);
    shutting_down_ = true;
    for (const std::shared_ptr<Run>& run : queue_) {
      std::lock_guard<std::mutex> rl(run->m_);
      run->status_.extra["stopped_by"] = stopped_by(kByShutdown, RunState::Queued);
      run->status_.state = RunState::Stopped;
      run->scene_.reset();
      try {
        write_status(run->dir, run->status_);
      } catch (const std::exception&) {
      }
    }
    queue_.clear();
    for (const auto& kv : runs_) {
      runs.push_back(kv.second);
      kv.second->stopped_by_service_ = true;
    }
    runs.insert(runs.end(), deleting_.begin(), deleting_.end());
    deleting_.clear();
  }
  for (const std::shared_ptr<Run>& run : runs) run->stop_ = true;
  // No thread is started once shutting_down_ is set, so thread_ is stable here.
  for (const std::shared_ptr<Run>& run : runs) run->join();
}

int RunManager::active() const {
  std::lock_guard<std::mutex> lock(m_);
  return active_;
}

int RunManager::queued() const {
  std::lock_guard<std::mutex> lock(m_);
  return static_cast<int>(queue_.size());
}

int RunManager::deleting() const {
  std::lock_guard<std::mutex> lock(m_);
  return static_cast<int>(std::count_if(deleting_.begin(), deleting_.end(),
                                        [](const auto& r) { return !r->ended_; }));
}

}  // namespace hopper::server
