#include "io/run_files.hpp"

#include "scene/failure.hpp"

#include <algorithm>
#include <cerrno>
#include <cinttypes>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>
#include <type_traits>
#include <utility>

namespace hopper {
namespace {

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw IoError(path + ": " + what);
}

std::string errno_text() { return std::strerror(errno); }

// status.json keys that are RunStatus fields (everything else goes to `extra`).
const char* const kStatusKeys[] = {"state",          "stage",      "stage_index", "time",
                                   "discharge_time", "step",       "progress",    "particles",
                                   "discharged",     "error",      "failure",     "wall_seconds",
                                   "particle_steps_per_s"};

constexpr std::string_view kStateNames[] = {"queued",   "running", "paused",
                                            "finished", "failed",  "stopped"};

bool is_status_key(const std::string& key) {
  for (const char* k : kStatusKeys) {
    if (key == k) return true;
  }
  return false;
}

template <class T>
void get(const nlohmann::json& j, const char* key, T& out) {
  const auto it = j.find(key);
  if (it == j.end()) return;
  bool ok = false;
  if constexpr (std::is_same_v<T, std::string>) {
    ok = it->is_string();
  } else if constexpr (std::is_floating_point_v<T>) {
    ok = it->is_number();
  } else {
    ok = it->is_number_integer();
  }
  if (!ok) {
    throw std::runtime_error(std::string("status: key \"") + key + "\" has the wrong type (" +
                             it->type_name() + ")");
  }
  out = it->get<T>();
}

// series.csv numbers. Energies and forces: %.10g, ten significant digits (relative error
// below 1e-10, far under the noise of a granular packing) at half the width of the %.17g that
// an exact round trip would need. Times the same: ten digits keep 1e-6 resolution up to
// t = 1e4, below any stable DEM time step, where a fixed %.6f would lose a sub-microsecond
// step and pad round values with zeros.
void put_float(std::string& line, double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  line += buf;
}

void put_int(std::string& line, std::int64_t v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%" PRId64, v);
  line += buf;
}

}  // namespace

// ---- status.json ---------------------------------------------------------------------------

std::string_view to_string(RunState s) { return kStateNames[static_cast<std::size_t>(s)]; }

std::optional<RunState> run_state_from_string(std::string_view name) {
  for (std::size_t k = 0; k < std::size(kStateNames); ++k) {
    if (kStateNames[k] == name) return static_cast<RunState>(k);
  }
  return std::nullopt;
}

std::ostream& operator<<(std::ostream& out, RunState s) { return out << to_string(s); }

nlohmann::json to_json(const RunStatus& s) {
  nlohmann::json j = nlohmann::json::object();
  j["state"] = to_string(s.state);
  j["stage"] = s.stage;
  j["stage_index"] = s.stage_index;
  j["time"] = s.time;
  j["discharge_time"] = s.discharge_time;
  j["step"] = s.step;
  j["progress"] = s.progress;
  j["particles"] = s.particles;
  j["discharged"] = s.discharged;
  if (!s.error.empty()) j["error"] = s.error;
  if (s.failure) j["failure"] = failure_name(*s.failure);
  j["wall_seconds"] = s.wall_seconds;
  j["particle_steps_per_s"] = s.particle_steps_per_s;
  if (s.extra.is_object()) {
    for (const auto& [key, value] : s.extra.items()) {
      if (!is_status_key(key)) j[key] = value;
    }
  }
  return j;
}

RunStatus status_from_json(const nlohmann::json& j) {
  if (!j.is_object()) throw std::runtime_error("status: not a JSON object");
  RunStatus s;
  std::string state = std::string(to_string(s.state));
  get(j, "state", state);
  const std::optional<RunState> known = run_state_from_string(state);
  if (!known) throw std::runtime_error("status: unknown state \"" + state + "\"");
  s.state = *known;
  std::string failure;
  get(j, "failure", failure);
  FailureKind kind{};
  if (!failure.empty() && failure_from_name(failure, kind)) s.failure = kind;
  get(j, "stage", s.stage);
  get(j, "stage_index", s.stage_index);
  get(j, "time", s.time);
  get(j, "discharge_time", s.discharge_time);
  get(j, "step", s.step);
  get(j, "progress", s.progress);
  get(j, "particles", s.particles);
  get(j, "discharged", s.discharged);
  get(j, "error", s.error);
  get(j, "wall_seconds", s.wall_seconds);
  get(j, "particle_steps_per_s", s.particle_steps_per_s);
  for (const auto& [key, value] : j.items()) {
    if (!is_status_key(key)) s.extra[key] = value;
  }
  return s;
}

nlohmann::json to_json(const RenderQueueStatus& s) {
  return {{"queued", s.queued},         {"images_written", s.images_written},
          {"files_written", s.files_written}, {"busy_seconds", s.busy_seconds},
          {"wait_seconds", s.wait_seconds}, {"errors", s.errors},
          {"cancelled", s.cancelled},       {"done", s.done}};
}

nlohmann::json to_json(const AveragerStatus& a, double run_wall_seconds) {
  return {{"waiting", a.waiting},
          {"frames_requested", a.frames_requested},
          {"frames_written", a.frames_written},
          {"frames_skipped", a.frames_skipped},
          {"queued", a.queued},
          {"held", a.held},
          {"samples", a.samples},
          {"wait_seconds", a.wait_seconds},
          {"busy_seconds", a.busy_seconds},
          {"last_frame_seconds", a.last_frame_seconds},
          {"done", a.done},
          {"busy_per_wall", run_wall_seconds > 0 ? a.busy_seconds / run_wall_seconds : 0.0}};
}

void write_status(const std::string& run_dir, const RunStatus& s) {
  write_json_file((std::filesystem::path(run_dir) / "status.json").string(), to_json(s));
}

RunStatus read_status(const std::string& run_dir) {
  const std::string path = (std::filesystem::path(run_dir) / "status.json").string();
  const nlohmann::json j = read_json_file(path);
  try {
    return status_from_json(j);
  } catch (const std::runtime_error& e) {
    fail(path, e.what());
  }
}

// ---- JSON files ----------------------------------------------------------------------------

void write_json_file(const std::string& path, const nlohmann::json& j) {
  const std::string tmp = path + ".tmp";
  const std::string text = j.dump(2) + "\n";
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) fail(tmp, "cannot create: " + errno_text());
  const bool written = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  const int write_errno = errno;
  // fclose flushes: its result tells whether the data reached the OS.
  const bool closed = std::fclose(f) == 0;
  if (!written || !closed) {
    const std::string why = std::strerror(written ? errno : write_errno);
    std::remove(tmp.c_str());
    fail(tmp, "cannot write: " + why);
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);  // atomic replacement on POSIX
  if (ec) {
    std::remove(tmp.c_str());
    fail(path, "cannot replace with " + tmp + ": " + ec.message());
  }
}

nlohmann::json read_json_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open: " + errno_text());
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) fail(path, "cannot read: " + errno_text());
  try {
    return nlohmann::json::parse(text.str());
  } catch (const nlohmann::json::exception& e) {
    fail(path, std::string("not valid JSON: ") + e.what());
  }
}

// ---- series.csv ----------------------------------------------------------------------------

const char* const kSeriesHeader =
    "time,stage,particles,discharged,kinetic_energy,wall_force_x,wall_force_y,wall_force_z,"
    "discharge_time,rotational_energy,potential_energy,elastic_energy,contacts,mass";

SeriesWriter::SeriesWriter(const std::string& path) : path_(path) {
  file_ = std::fopen(path_.c_str(), "wb");
  if (file_ == nullptr) fail(path_, "cannot create: " + errno_text());
  if (std::fputs(kSeriesHeader, file_) < 0 || std::fputc('\n', file_) == EOF ||
      std::fflush(file_) != 0) {
    const std::string why = errno_text();
    close();
    fail(path_, "cannot write the header: " + why);
  }
  bytes_ = static_cast<std::int64_t>(std::strlen(kSeriesHeader)) + 1;
}

SeriesWriter SeriesWriter::reopen(const std::string& path, std::int64_t bytes, std::int64_t rows) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) fail(path, "cannot continue: " + ec.message());
  if (static_cast<std::int64_t>(size) < bytes) {
    fail(path, "holds " + std::to_string(size) + " bytes, fewer than the " + std::to_string(bytes) +
                   " the checkpoint was taken after");
  }
  std::filesystem::resize_file(path, static_cast<std::uintmax_t>(bytes), ec);
  if (ec) fail(path, "cannot cut back to the checkpoint: " + ec.message());
  SeriesWriter w;
  w.path_ = path;
  w.file_ = std::fopen(path.c_str(), "ab");
  if (w.file_ == nullptr) fail(path, "cannot open to continue: " + errno_text());
  w.rows_ = rows;
  w.bytes_ = bytes;
  return w;
}

SeriesWriter::~SeriesWriter() { close(); }

SeriesWriter::SeriesWriter(SeriesWriter&& other) noexcept
    : path_(std::move(other.path_)),
      file_(std::exchange(other.file_, nullptr)),
      rows_(other.rows_),
      bytes_(other.bytes_) {}

SeriesWriter& SeriesWriter::operator=(SeriesWriter&& other) noexcept {
  if (this != &other) {
    close();
    path_ = std::move(other.path_);
    file_ = std::exchange(other.file_, nullptr);
    rows_ = other.rows_;
    bytes_ = other.bytes_;
  }
  return *this;
}

void SeriesWriter::close() {
  if (file_ != nullptr) {
    std::fclose(file_);
    file_ = nullptr;
  }
}

void SeriesWriter::append(const SeriesRow& r) {
  if (file_ == nullptr) fail(path_, "append to a closed series writer");
  std::string line;
  line.reserve(256);
  put_float(line, r.time);
  line += ',';
  put_int(line, r.stage);
  line += ',';
  put_int(line, r.particles);
  line += ',';
  put_int(line, r.discharged);
  line += ',';
  put_float(line, r.kinetic_energy);
  for (int k = 0; k < 3; ++k) {
    line += ',';
    put_float(line, r.wall_force[k]);
  }
  line += ',';
  put_float(line, r.discharge_time);
  line += ',';
  put_float(line, r.rotational_energy);
  line += ',';
  put_float(line, r.potential_energy);
  line += ',';
  put_float(line, r.elastic_energy);
  line += ',';
  put_int(line, r.contacts);
  line += ',';
  put_float(line, r.mass);
  line += '\n';
  // One fwrite of the whole line, then fflush: a process killed after append returns leaves
  // the row complete in the file.
  if (std::fwrite(line.data(), 1, line.size(), file_) != line.size() || std::fflush(file_) != 0) {
    fail(path_, "cannot write row " + std::to_string(rows_ + 1) + ": " + errno_text());
  }
  ++rows_;
  bytes_ += static_cast<std::int64_t>(line.size());
}

std::vector<SeriesRow> read_series(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open: " + errno_text());
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto fields = [](const std::string& line) {
    std::vector<std::string> out;
    std::size_t start = 0;
    for (std::size_t k = 0; k <= line.size(); ++k) {
      if (k == line.size() || line[k] == ',') {
        out.push_back(line.substr(start, k - start));
        start = k + 1;
      }
    }
    return out;
  };
  std::vector<std::string> lines;
  std::size_t start = 0;
  for (std::size_t k = 0; k < text.size(); ++k) {
    if (text[k] != '\n') continue;
    lines.push_back(text.substr(start, k - start));
    start = k + 1;
  }
  if (lines.empty()) fail(path, "no header line");
  const std::vector<std::string> header = fields(lines[0]);
  const auto column = [&](const char* name, bool required) -> int {
    for (std::size_t k = 0; k < header.size(); ++k)
      if (header[k] == name) return static_cast<int>(k);
    if (required) fail(path, std::string("no column ") + name);
    return -1;
  };
  const int c_time = column("time", true), c_stage = column("stage", true),
            c_particles = column("particles", true), c_discharged = column("discharged", true),
            c_ke = column("kinetic_energy", true), c_fx = column("wall_force_x", true),
            c_fy = column("wall_force_y", true), c_fz = column("wall_force_z", true),
            c_dt = column("discharge_time", false), c_rot = column("rotational_energy", false),
            c_pot = column("potential_energy", false), c_el = column("elastic_energy", false),
            c_contacts = column("contacts", false), c_mass = column("mass", false);
  std::vector<SeriesRow> rows;
  for (std::size_t n = 1; n < lines.size(); ++n) {
    if (lines[n].empty()) continue;
    const std::vector<std::string> f = fields(lines[n]);
    const auto number = [&](int c) {
      if (c < 0) return 0.0;
      if (static_cast<std::size_t>(c) >= f.size()) {
        fail(path, "line " + std::to_string(n + 1) + ": too few fields");
      }
      char* end = nullptr;
      const double v = std::strtod(f[c].c_str(), &end);
      if (f[c].empty() || *end != 0) {
        fail(path, "line " + std::to_string(n + 1) + ": '" + f[c] + "' is not a number");
      }
      return v;
    };
    SeriesRow r;
    r.time = number(c_time);
    r.stage = static_cast<int>(number(c_stage));
    r.particles = static_cast<std::int64_t>(number(c_particles));
    r.discharged = static_cast<std::int64_t>(number(c_discharged));
    r.kinetic_energy = number(c_ke);
    r.wall_force = {number(c_fx), number(c_fy), number(c_fz)};
    r.discharge_time = c_dt >= 0 ? number(c_dt) : r.time;
    r.rotational_energy = number(c_rot);
    r.potential_energy = number(c_pot);
    r.elastic_energy = number(c_el);
    r.contacts = static_cast<std::int64_t>(number(c_contacts));
    r.mass = number(c_mass);
    rows.push_back(r);
  }
  return rows;
}

SeriesChunk read_series_chunk(const std::string& path, std::uint64_t from, std::size_t max_bytes) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open: " + errno_text());
  std::string header;
  if (!std::getline(in, header) || in.eof()) fail(path, "no header line");
  const std::uint64_t body = header.size() + 1;
  SeriesChunk c;
  for (std::size_t start = 0;;) {
    const std::size_t comma = header.find(',', start);
    c.columns.push_back(header.substr(start, comma - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  c.data.resize(c.columns.size());
  in.seekg(0, std::ios::end);
  const auto size = static_cast<std::uint64_t>(in.tellg());
  if (from == 0) from = body;
  if (from > size) {
    throw std::invalid_argument("from: " + std::to_string(from) + " is past the end of " +
                                "series.csv (" + std::to_string(size) + " bytes)");
  }
  if (from < body) {
    throw std::invalid_argument("from: " + std::to_string(from) +
                                " is inside the header (rows begin at " + std::to_string(body) +
                                ")");
  }
  if (from > body) {
    in.seekg(static_cast<std::streamoff>(from - 1));
    if (in.get() != '\n') {
      throw std::invalid_argument("from: " + std::to_string(from) +
                                  " is not the start of a row (give 0 or an earlier answer's next)");
    }
  }
  // Complete rows only: a last line without its newline is still being written. A row longer
  // than max_bytes is read whole all the same.
  std::string text;
  std::size_t used = 0;
  for (std::uint64_t want = std::max<std::size_t>(max_bytes, 1);; want *= 2) {
    in.clear();
    in.seekg(static_cast<std::streamoff>(from));
    text.assign(static_cast<std::size_t>(std::min<std::uint64_t>(size - from, want)), '\0');
    in.read(text.data(), static_cast<std::streamsize>(text.size()));
    text.resize(static_cast<std::size_t>(in.gcount()));
    const std::size_t end = text.rfind('\n');
    used = end == std::string::npos ? 0 : end + 1;
    if (used > 0 || from + text.size() >= size) break;
  }
  c.from = from;
  c.next = from + used;
  c.more = from + text.size() < size && used > 0;
  std::size_t line_start = 0;
  while (line_start < used) {
    const std::size_t line_end = text.find('\n', line_start);
    std::size_t k = 0, start = line_start;
    for (; k < c.columns.size(); ++k) {
      const std::size_t stop = std::min(text.find(',', start), line_end);
      char* e = nullptr;
      const std::string field = text.substr(start, stop - start);
      const double v = std::strtod(field.c_str(), &e);
      if (field.empty() || *e != 0) {
        fail(path, "byte " + std::to_string(from + start) + ": '" + field + "' is not a number");
      }
      c.data[k].push_back(v);
      start = stop + 1;
      if (stop == line_end) {
        ++k;
        break;
      }
    }
    if (k != c.columns.size() || start != line_end + 1) {
      fail(path, "byte " + std::to_string(from + line_start) + ": a row of another length than "
                     "the header");
    }
    ++c.rows;
    line_start = line_end + 1;
  }
  return c;
}

}  // namespace hopper
