// The service's runs (SPEC.md "HTTP API", "A run directory"): each run in its own directory of
// the data directory, named by its id, simulated by run_scene (run/run.hpp) on a thread of
// its own. At most max_concurrent runs are simulated at once; the others wait in a queue in
// order of creation (state "queued"). Pause, resume and stop set the run's atomics, which the
// simulation checks between steps, and wait (a bounded time) until its status says so.
//
// The live status of a run is what run_scene hands to on_status (every status_period), so
// GET /api/runs/{id} shows progress between the writes of status.json.
//
// After a restart the runs in the data directory are listed again: finished, failed and stopped
// ones as they are; those that were queued, running or paused are marked stopped (their
// status.json rewritten), since their simulation ended with the process. A stopped run is
// "resumable" when it has a checkpoint to continue from (run/run.hpp resume_run: to the bit the
// run never interrupted) or never started; resume queues it again (resume_interrupted: every
// run the restart stopped, at start).
//
// Lifetime: runs are held by shared_ptr, so a request that found a run keeps it valid while it
// answers even if the run is deleted meanwhile. Deleting stops the run, joins its thread, then
// takes the run's files lock exclusively (render jobs hold it shared) and removes the directory.
// Lock order: the manager's mutex before a run's mutex.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <shared_mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "io/run_files.hpp"
#include "io/scene_json.hpp"

namespace hopper::server {

// A request the service refuses: the HTTP status it calls for and a message for {"error": ...}.
struct ServiceError : std::runtime_error {
  ServiceError(int status_code, const std::string& message)
      : std::runtime_error(message), status(status_code) {}
  int status;
};

struct ManagerOptions {
  std::string data_dir = "runs";
  std::string scenes_dir;             // the presets: NAME.json
  int max_concurrent = 1;             // runs simulated at once
  int max_queued = 16;                // runs waiting for a free slot
  int max_runs = 200;                 // runs stored in the data directory
  std::int64_t max_particles = 200000;  // a scene with more is refused
  int threads = 0;                    // OpenMP threads per run (0 = all cores)
  double status_period = 0.2;         // live status and status.json refresh [wall s]
  double control_wait = 3.0;          // pause/resume/stop wait this long for the new state [s]
  bool resume_interrupted = false;    // hopper serve --resume: resume the runs a restart stopped
};

class RunManager;

// One run. The id, name and directory never change; everything else is guarded.
class Run {
 public:
  Run(std::string id, std::string name, std::string dir, RunStatus status, double created);
  ~Run();
  Run(const Run&) = delete;
  Run& operator=(const Run&) = delete;

  const std::string id, name, dir;
  const double created;  // seconds since 1970 (for a recovered run: its scene.json's time)

  RunStatus status() const;

  // Held shared while something reads or writes the run's files on its behalf (the render
  // worker); exclusively by delete, which then sets `deleted`. Check `deleted` under the lock.
  std::shared_mutex files_mutex;
  bool deleted = false;  // guarded by files_mutex

 private:
  friend class RunManager;
  mutable std::mutex m_;
  std::condition_variable changed_;  // notified at every status update
  RunStatus status_;
  std::optional<LoadedScene> scene_;  // until its simulation starts
  bool stopped_by_service_ = false;  // shutdown stopped it (guarded by the manager's mutex)
  bool resume_ = false;  // its next simulation continues from checkpoint.h5 (guarded by the
                         // manager's mutex)
  std::atomic<bool> stop_{false}, pause_{false};
  std::thread thread_;   // set under the manager's mutex before shutdown, joined by join()
  std::mutex join_m_;    // delete and shutdown may both join
  void join();
};

class RunManager {
 public:
  // Creates data_dir if needed and recovers the runs found there (see above).
  explicit RunManager(ManagerOptions options);
  ~RunManager();  // shutdown()
  RunManager(const RunManager&) = delete;
  RunManager& operator=(const RunManager&) = delete;

  // A new run from a POST /api/runs body: a scene, or {"preset": NAME, "set": {KEY.PATH:
  // VALUE}}. Validates it (ServiceError 400 naming the key, 413 above max_particles, 429 when
  // max_runs are stored, 503 when the queue is full), writes scene.json and status.json
  // (queued) into a new directory and queues it. Returns the id.
  std::string create(const nlohmann::json& body);

  // The run of that id, or nullptr (also for a string that is not a run id).
  std::shared_ptr<Run> find(const std::string& id) const;
  // Like find, but throws ServiceError 404.
  std::shared_ptr<Run> get(const std::string& id) const;

  // A stopped run that resume can continue: it has a checkpoint, or it never started.
  static bool resumable(const Run& run, const RunStatus& status);
  // status.json's content (live) plus id, name and, for a stopped run, resumable.
  static nlohmann::json status_json(const Run& run);
  // Every run's summary, newest first.
  nlohmann::json list() const;
  // The bundled scenes: [{name, description, scene}], by name.
  nlohmann::json presets() const;

  // Each returns the new status (status_json); ServiceError 404 unknown, 409 when the state
  // does not allow it: pause needs running, resume needs paused or a resumable stopped run
  // (which it queues again: state queued, then running), stop needs queued, running or paused.
  nlohmann::json pause(const std::string& id);
  nlohmann::json resume(const std::string& id);
  nlohmann::json stop(const std::string& id);
  // Stops the run if it runs, waits for its thread and any render job on it, removes its
  // directory. ServiceError 404 unknown.
  void remove(const std::string& id);

  // Stops every run (queued ones are marked stopped), joins their threads. Idempotent; after it,
  // create refuses with 503.
  void shutdown();

  const ManagerOptions& options() const { return opt_; }
  int active() const;  // runs being simulated
  int queued() const;

 private:
  void recover();
  nlohmann::json resume_stopped(const std::shared_ptr<Run>& run);
  void schedule();  // with m_ held: start queued runs while slots are free
  void execute(const std::shared_ptr<Run>& run);
  LoadedScene scene_from_body(const nlohmann::json& body) const;
  std::vector<std::string> preset_names() const;
  nlohmann::json wait_for(Run& run, bool (*done)(RunState state));

  ManagerOptions opt_;
  mutable std::mutex m_;
  std::map<std::string, std::shared_ptr<Run>> runs_;
  std::deque<std::shared_ptr<Run>> queue_;
  int active_ = 0;
  double last_created_ = 0;
  bool shutting_down_ = false;
};

}  // namespace hopper::server
