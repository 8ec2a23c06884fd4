// The small files of a run directory (SPEC.md, "A run directory"): status.json, series.csv,
// and atomic JSON writes (scene.json). snapshots.h5 is in snapshot_h5.hpp.
//
// Crash safety: status.json and every JSON file are replaced by rename, so a reader sees the
// old or the new content, never a mix; series.csv is flushed after every row, so a killed
// process leaves every earlier row complete.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

#include "analysis/averager.hpp"
#include "scene/failure.hpp"

namespace hopper {

// The state of a run (status.json "state"). Queued: waiting for a slot; running and paused:
// being simulated (paused waits between steps); finished, failed and stopped: ended.
enum class RunState { Queued, Running, Paused, Finished, Failed, Stopped };
std::string_view to_string(RunState s);
// nullopt for a name that is not a state.
std::optional<RunState> run_state_from_string(std::string_view name);
std::ostream& operator<<(std::ostream& out, RunState s);
constexpr bool is_active(RunState s) { return s == RunState::Running || s == RunState::Paused; }
constexpr bool is_final(RunState s) {
  return s == RunState::Finished || s == RunState::Failed || s == RunState::Stopped;
}

// status.json.
struct RunStatus {
  RunState state = RunState::Queued;
  std::string stage;             // current stage name
  int stage_index = 0;
  double time = 0;            // since the start [sqrt(d/g)]
  double discharge_time = 0;  // since the orifice opened [sqrt(d/g)]
  std::int64_t step = 0;
  double progress = 0;  // 0..1
  std::int64_t particles = 0;
  std::int64_t discharged = 0;
  std::string error;                // when failed; the key is left out when empty
  std::optional<FailureKind> failure;  // when failed: what kind ("failure", failure_name)
  double wall_seconds = 0;          // elapsed wall-clock time [s]
  double particle_steps_per_s = 0;  // particles x steps per wall-clock second
  // Further keys, written after the ones above (a key of the same name as a field above is
  // ignored: the field wins). Reading puts every unknown key here.
  nlohmann::json extra = nlohmann::json::object();
};

nlohmann::json to_json(const RunStatus& s);

// status.json "render": the run's render thread (run/render_queue.hpp).
struct RenderQueueStatus {
  std::size_t queued = 0;           // jobs waiting or being drawn
  int images_written = 0;           // PNGs
  int files_written = 0;            // .vtu files
  double busy_seconds = 0;          // wall time spent drawing and writing [s]
  double wait_seconds = 0;          // time push waited for room [s]
  std::vector<std::string> errors;  // "force_network at 10: ..." (a failure does not stop the run)
  int cancelled = 0;                // jobs dropped by a stop of the run (RenderQueue::cancel)
  bool done = false;
};
nlohmann::json to_json(const RenderQueueStatus& s);

// status.json "averaging": the run's averaging thread (analysis/averager.hpp), with its keep-up
// ratio busy_per_wall = busy_seconds / the run's wall time so far.
nlohmann::json to_json(const AveragerStatus& a, double run_wall_seconds);
// Missing keys keep their defaults. Throws std::runtime_error naming a key of the wrong type.
RunStatus status_from_json(const nlohmann::json& j);

// Writes RUN_DIR/status.json atomically (RUN_DIR/status.json.tmp, then rename over). One writer
// per run directory: two concurrent writers would share the temporary file.
void write_status(const std::string& run_dir, const RunStatus& s);
// Throws std::runtime_error naming the file when it is missing, unreadable or not a status.
RunStatus read_status(const std::string& run_dir);

// One row of series.csv.
struct SeriesRow {
  double time = 0;  // [sqrt(d/g)]
  int stage = 0;    // stage index
  std::int64_t particles = 0;
  std::int64_t discharged = 0;
  double kinetic_energy = 0;            // total: translational + rotational [m g d]
  Eigen::Vector3d wall_force{0, 0, 0};  // by all particles on all walls [m g]
  double discharge_time = 0;            // [sqrt(d/g)]
  double rotational_energy = 0;         // [m g d]
  double potential_energy = 0;          // gravitational [m g d]
  double elastic_energy = 0;            // stored in the contacts [m g d]
  std::int64_t contacts = 0;
  double mass = 0;  // of the particles in the simulation: their weight is mass |g| [m]
};

// The header line of series.csv, without the newline. SPEC.md fixes its first eight columns.
extern const char* const kSeriesHeader;

// Writes series.csv: the header on construction (truncating the file), then one line per
// append, each flushed to the OS before append returns.
class SeriesWriter {
 public:
  // Throws std::runtime_error naming the file.
  explicit SeriesWriter(const std::string& path);
  // Continues an existing file cut back to its first `bytes` bytes, which hold the header and
  // `rows` rows (a resumed run). Throws std::runtime_error naming the file when it is shorter.
  static SeriesWriter reopen(const std::string& path, std::int64_t bytes, std::int64_t rows);
  // Bytes written so far (the header and every row).
  std::int64_t bytes() const { return bytes_; }
  ~SeriesWriter();
  SeriesWriter(const SeriesWriter&) = delete;
  SeriesWriter& operator=(const SeriesWriter&) = delete;
  SeriesWriter(SeriesWriter&& other) noexcept;
  SeriesWriter& operator=(SeriesWriter&& other) noexcept;

  // Throws std::runtime_error naming the file when the write fails (e.g. disk full).
  void append(const SeriesRow& row);
  // Closes the file; further appends throw. Also done by the destructor.
  void close();
  std::int64_t rows() const { return rows_; }
  const std::string& path() const { return path_; }

 private:
  SeriesWriter() = default;
  std::string path_;
  std::FILE* file_ = nullptr;
  std::int64_t rows_ = 0;
  std::int64_t bytes_ = 0;
};

// Reads series.csv back: every complete row (a last line without its newline, left by a killed
// writer, is left out), columns found by the header's names, so that files with fewer columns
// (the eight SPEC.md fixes) read too, the others keeping their defaults. Throws
// std::runtime_error naming the file when it cannot be read, lacks one of the eight columns, or
// a field is not a number.
std::vector<SeriesRow> read_series(const std::string& path);

// Part of series.csv as columns, for a reader following a growing file (the dashboard): the
// complete rows from byte `from` on (0: the first row after the header; otherwise the start of
// a row, as `next` of an earlier chunk), at most about `max_bytes` of them. Every field is a
// number, so each column is an array of doubles.
struct SeriesChunk {
  std::vector<std::string> columns;        // the header's names
  std::vector<std::vector<double>> data;   // per column, the rows read
  std::uint64_t from = 0, next = 0;        // byte offsets of the first row read and after the last
  std::size_t rows = 0;
  bool more = false;                       // stopped at max_bytes before the last complete row
};
// Throws std::invalid_argument when `from` is past the end of the file or not the start of a
// row, std::runtime_error naming the file when it cannot be read or a field is not a number.
SeriesChunk read_series_chunk(const std::string& path, std::uint64_t from,
                              std::size_t max_bytes = 4 << 20);

// Writes `j` to `path` atomically (PATH.tmp, then rename over), pretty-printed with 2 spaces
// and a final newline. Throws std::runtime_error naming the file.
void write_json_file(const std::string& path, const nlohmann::json& j);
// Reads and parses a JSON file. Throws std::runtime_error naming the file.
nlohmann::json read_json_file(const std::string& path);

}  // namespace hopper
