#include "app/sweep.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <tuple>

#include "analysis/contact_checks.hpp"
#include "analysis/discharge.hpp"
#include "analysis/probe_points.hpp"
#include "app/cli.hpp"
#include "run/replay.hpp"
#include "run/run.hpp"
#include "io/fields_h5.hpp"
#include "io/run_files.hpp"
#include "io/scene_json.hpp"
#include "render/images.hpp"
#include "sim/sources.hpp"

namespace hopper {

const char* const kSweepHelp =
    "usage: hopper sweep SCENE.json --vary KEY.PATH=V1,V2,... [--vary ...]\n"
    "                    [--reference KEY.PATH=V]... [--out DIR] [--threads K] [--set "
    "KEY.PATH=VALUE]...\n"
    "\n"
    "Runs the scene once per combination of the varied values (the cartesian product, the first\n"
    "--vary slowest), each into DIR/runs/NNN/, and writes DIR/sweep.csv, DIR/pareto.png (errors\n"
    "against wall time) and DIR/sweep.json, and prints a table. DIR defaults to sweeps/<name>.\n"
    "\n"
    "  --vary KEY=V1,V2,...  values are JSON as for --set; the list is cut at commas outside [],\n"
    "                        {} and strings: --vary 'effects={},{\"friction\":false}'. The key\n"
    "                        `threads` varies the thread count of the runs.\n"
    "  --reference KEY=V     the reference row's value of a varied key (default: its first value)\n"
    "  --threads K           threads of every run (default: all cores)\n"
    "  --set KEY=VALUE       applied to the scene before the varied values\n"
    "\n"
    "Keys under averaging. only change the averaging: their combinations share one simulation\n"
    "(run with averaging.times=[] and snapshots, with contacts when a field needs them, at an\n"
    "interval no coarser than the finest sample_interval asked; the overrides are printed),\n"
    "whose averaging is replayed over its snapshots into DIR/runs/NNN/averaging/RRR/fields.h5\n"
    "(RRR: the row). The replays use all cores.\n"
    "\n"
    "sweep.csv columns (empty where a value does not exist; a column no row has is left out):\n"
    "  <key path>            the varied values, one column per --vary\n"
    "  wall_seconds          the row's simulation (fill, settle, discharge, in-run averaging and\n"
    "                        images as the scene asks), plus its replay for an averaging row\n"
    "  particle_steps_per_s  of the row's simulation: particles x steps (from series.csv, as the\n"
    "                        particles leave) over its wall time\n"
    "  packing_fraction      of the settled bed when the orifice opened\n"
    "  bed_height            the same, in d\n"
    "  discharge_rate        least-squares slope of discharged vs time over the series.csv rows\n"
    "                        where 10-60 % of the initial particles have left, particles per\n"
    "                        sqrt(d/g); empty when the run did not get past 60 %\n"
    "  corner_stress         T_zz at the bottom corner (r = R - 1.5, z = 1.5) from fields.h5, "
    "mean\n"
    "                        over its frames, pi rho_p d g / 6 (compression < 0)\n"
    "  restitution           (time_step or material.* varied) rebound of a head-on impact of two\n"
    "                        spheres of the scene's smallest diameter at relative speed 1,\n"
    "                        simulated with the row's material and time step\n"
    "  contact_time          the same impact with c_n = 0: touching to apart, sqrt(d/g)\n"
    "  vz_<probe>, trT_<probe>  (averaging.* varied) u_z and T_rr+T_thth+T_zz at the probes, mean\n"
    "                        over the frames; probes: axis12 (r = 0, z = 12 D/20: the paper's\n"
    "                        point scaled to the hopper), orifice (r = 0, z = 2 D/20), wall12\n"
    "                        (r = R - 1.5, z = 12 D/20), corner (r = R - 1.5, z = 1.5)\n"
    "  <metric>_error        for each metric from packing_fraction on: (v - v_ref) / |v_ref|, the\n"
    "                        relative difference from the reference row (0 there)\n"
    "  restitution_vs_closed_form   simulated e over e(c_n) - 1, with c_n = -sqrt(5/6) beta,\n"
    "                        beta = ln e / sqrt(ln^2 e + pi^2) (c_n = 0.3: e = 0.3352)\n"
    "  contact_time_vs_closed_form  simulated t_c over Hertz's 2.868 (m*^2/(R* E*^2 v))^(1/5) - 1\n"
    "  energy_drift          (time_step or material.* varied) relative change of the total energy\n"
    "                        of 27 elastic frictionless spheres in a closed box, no gravity, over\n"
    "                        20 time units (0 for exact integration)\n"
    "  <q>_<probe>_bias, <q>_<probe>_noise   mean and standard deviation over the frames of the\n"
    "                        row's value minus the reference's at the same frame time, relative "
    "to\n"
    "                        the largest rms of q over the probes in the reference\n"
    "  field_error           the largest sqrt(bias^2 + noise^2) over probes and quantities\n"
    "  simulation_seconds, averaging_seconds   the row's simulation and replay wall times\n"
    "  frame_seconds         averaging wall time per frame (replay, or the in-run averaging\n"
    "                        thread's busy time)\n"
    "  frames                frames in the row's fields.h5\n"
    "  beverloo_rate         C rho_b sqrt(g) (D0 - k d)^(5/2) / <m>, C = 0.58, k = 1.5, measured\n"
    "                        bulk density, particles per sqrt(d/g)\n"
    "  load_average          1-minute load average when the row ended (wall times are noisy on a\n"
    "                        shared machine: compare rows of one sweep)\n"
    "  state                 finished, failed (numerical failure: its metrics are empty), "
    "stopped,\n"
    "                        not_run\n"
    "  run_dir, fields, error   the row's run directory and fields.h5 (relative to DIR), and why\n"
    "                        it failed\n"
    "\n"
    "Refused with exit 2 before anything runs: an unknown key, a value the scene's validation\n"
    "refuses (every combination is checked first), a key varied twice, an empty list or value,\n"
    "a --reference of a key not varied or of a value not in its list.\n"
    "Exit codes: 0 done (rows may have failed: see state), 1 stopped or an error, 2 bad input.\n";

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---- The one adapter ------------------------------------------------------------------------
// Every call the sweep makes into the run layer (run_scene, average_run, run/) and every read of
// a scene's averaging section is in engine().
struct EngineCall {
  enum class What { AveragingOf, Simulate, Replay } what = What::AveragingOf;
  const LoadedScene* scene = nullptr;  // AveragingOf, Simulate
  std::string out_dir;                 // Simulate: the run directory; Replay: where fields.h5 goes
  std::string run_dir;                 // Replay: the simulated run
  std::vector<std::string> sets;       // Replay: "averaging.KEY=VALUE" for its scene.json
  int threads = 0;                     // Simulate
  const std::atomic<bool>* stop = nullptr;
  std::function<void(const RunStatus&)> on_status;  // Simulate
};
struct EngineAnswer {
  std::vector<double> times;    // AveragingOf: averaging.times
  double sample_interval = 0;   // AveragingOf
  bool needs_contacts = false;  // AveragingOf: stress, couple stress or spin supply asked
  RunStatus status;             // Simulate
  std::string fields_path;      // Replay
  int frames_written = 0;       // Replay
  bool stopped = false;         // Replay
};
EngineAnswer engine(const EngineCall& call) {
  EngineAnswer a;
  switch (call.what) {
    case EngineCall::What::AveragingOf: {
      const AveragingSettings& s = call.scene->scene.averaging;
      a.times = s.times;
      a.sample_interval = s.sample_interval;
      a.needs_contacts = s.fields.needs_contacts();
      break;
    }
    case EngineCall::What::Simulate: {
      RunOptions o;
      o.out_dir = call.out_dir;
      o.threads = call.threads;
      o.stop = call.stop;
      o.on_status = call.on_status;
      a.status = run_scene(*call.scene, o);
      break;
    }
    case EngineCall::What::Replay: {
      AverageOptions o;
      o.run_dir = call.run_dir;
      o.out_dir = call.out_dir;
      o.sets = call.sets;
      o.stop = call.stop;
      const AverageResult r = average_run(o);
      a.fields_path = r.fields_path;
      a.frames_written = r.frames_written;
      a.stopped = r.stopped;
      break;
    }
  }
  return a;
}

// ---- Small helpers ---------------------------------------------------------------------------

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\n\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\n\r");
  return s.substr(b, e - b + 1);
}

// A value's JSON, as apply_set reads it.
json value_json(const std::string& text) { return parse_set_value(text); }

double load_average() {
  std::ifstream in("/proc/loadavg");
  double v = kNaN;
  if (in) in >> v;
  return v;
}

std::string format_number(double v) {
  if (!std::isfinite(v)) return "";
  char b[40];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

bool starts_with(const std::string& s, const std::string& p) { return s.rfind(p, 0) == 0; }

// "007": run and row directory names, three digits at least.
std::string numbered(std::size_t n) {
  std::string s = std::to_string(n);
  return s.size() >= 3 ? s : std::string(3 - s.size(), '0') + s;
}

// The metrics that fit the knobs varied.
bool impact_knob(const std::string& key) {
  return key == "time_step" || key == "material" || starts_with(key, "material.");
}

// ---- Rows ------------------------------------------------------------------------------------

// What a row holds: its metrics by column name (NaN = empty) and its state.
struct Row {
  std::vector<std::size_t> combination;
  std::size_t group = 0;  // its simulation
  std::string state = "not_run", error;
  std::string run_dir, fields;  // relative to the sweep's directory
  std::map<std::string, double> v;
  double value(const std::string& k) const {
    const auto it = v.find(k);
    return it == v.end() ? kNaN : it->second;
  }
};

// A simulation shared by the rows of one combination of the non-averaging keys.
struct Group {
  std::vector<std::size_t> rows;
  LoadedScene scene;                   // what is simulated (with the overrides)
  std::vector<std::string> overrides;  // "output.snapshot_interval=0.25 (scene: 5)"
  int threads = 0;
  std::string run_dir;  // relative
  bool replayed = false;
};

// The settled bed, the discharge rate and Beverloo from a finished run directory.
void simulation_metrics(const LoadedScene& loaded, const RunStatus& st, const fs::path& run_dir,
                        Row& row) {
  row.v["simulation_seconds"] = st.wall_seconds;
  row.v["wall_seconds"] = st.wall_seconds;
  double bulk = kNaN;
  if (st.extra.contains("packing")) {
    const json& p = st.extra["packing"];
    row.v["packing_fraction"] = p.value("packing_fraction", kNaN);
    row.v["bed_height"] = p.value("bed_height", kNaN);
    bulk = p.value("bulk_density", kNaN);
  }
  const fs::path series = run_dir / "series.csv";
  if (fs::exists(series)) {
    const std::vector<SeriesRow> rows = read_series(series.string());
    if (!rows.empty()) {
      std::vector<DischargePoint> pts;
      pts.reserve(rows.size());
      for (const SeriesRow& r : rows) {
        pts.push_back({r.time, static_cast<double>(r.discharged)});
      }
      // Particle-steps done: the particles of each row times the steps to the next (status.json's
      // figure multiplies every step by the particles left at the end, which a discharge
      // makes small).
      double particle_time = 0;
      for (std::size_t k = 0; k + 1 < rows.size(); ++k) {
        particle_time += static_cast<double>(rows[k].particles) * (rows[k + 1].time - rows[k].time);
      }
      if (st.wall_seconds > 0) {
        row.v["particle_steps_per_s"] = particle_time / loaded.scene.time_step / st.wall_seconds;
      }
      const double initial = static_cast<double>(rows.front().particles + rows.front().discharged);
      const DischargeFit fit = summarize_discharge(loaded.scene, pts, initial, bulk).fit;
      if (fit.reached) {
        row.v["discharge_rate"] = fit.rate;
        row.v["discharge_fit_from"] = fit.t_begin;
        row.v["discharge_fit_to"] = fit.t_end;
      }
    }
  }
  // Beverloo's rate needs no series: the one definition with the fit (analysis/discharge.hpp).
  const DischargeSummary d = summarize_discharge(loaded.scene, {}, 0, bulk);
  if (loaded.scene.hopper && std::isfinite(bulk) && d.sizes) row.v["beverloo_rate"] = d.beverloo;
}

double smallest_diameter(const Scene& s) {
  if (s.particles.kind == SourceKind::Fill) return s.particles.fill.diameter_min;
  double d = INFINITY;
  for (const ParticleInit& p : s.particles.list) d = std::min(d, p.diameter);
  return std::isfinite(d) ? d : 1.0;
}

// The frames of a fields.h5, by requested time.
struct FramesRead {
  std::vector<double> times;
  std::vector<FieldFrame> frames;
};
FramesRead read_frames(const fs::path& path) {
  FramesRead out;
  if (!fs::exists(path)) return out;
  for (const FieldFrameInfo& info : list_field_frames(path.string())) {
    StoredFieldFrame f = read_field_frame(path.string(), info.key);
    out.times.push_back(info.requested_time);
    out.frames.push_back(std::move(f.frame));
  }
  return out;
}

// The quantity at a point in each frame, in the order of `times` (NaN where a frame is
// missing).
std::vector<double> probe_series(const FramesRead& f, const std::vector<double>& times,
                                 ProbeQuantity q, const ProbePoint& p) {
  std::vector<double> out;
  for (const double t : times) {
    double v = kNaN;
    for (std::size_t k = 0; k < f.times.size(); ++k) {
      if (std::abs(f.times[k] - t) < 1e-9) v = probe_value(f.frames[k], q, p.r, p.z);
    }
    out.push_back(v);
  }
  return out;
}

constexpr ProbeQuantity kFieldQuantities[] = {ProbeQuantity::VelocityZ, ProbeQuantity::StressTrace};

// ---- The table and the files ------------------------------------------------------------------

struct ColumnSpec {
  std::string name;
  enum Kind { Key, Cost, Metric, MetricError, ErrorMetric, Info, Text } kind;
};

std::string percent(double v) {
  if (!std::isfinite(v)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%+.3g%%", 100 * v);
  return b;
}
std::string short_number(double v) {
  if (!std::isfinite(v)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

std::string make_table(const SweepPlan& plan, const std::vector<Row>& rows, std::size_t ref,
                       bool impact, bool averaging) {
  struct Col {
    std::string title;
    std::function<std::string(const Row&)> cell;
  };
  std::vector<Col> cols;
  cols.push_back({"row", nullptr});
  for (std::size_t a = 0; a < plan.axes.size(); ++a) {
    cols.push_back({plan.axes[a].key,
                    [&plan, a](const Row& r) { return plan.axes[a].values[r.combination[a]]; }});
  }
  cols.push_back({"state", [](const Row& r) { return r.state; }});
  cols.push_back({"wall_s", [](const Row& r) { return short_number(r.value("wall_seconds")); }});
  cols.push_back({"Mp-steps/s", [](const Row& r) {
                    return short_number(r.value("particle_steps_per_s") / 1e6);
                  }});
  cols.push_back({"rate", [](const Row& r) { return short_number(r.value("discharge_rate")); }});
  cols.push_back(
      {"rate_err", [](const Row& r) { return percent(r.value("discharge_rate_error")); }});
  cols.push_back(
      {"packing_err", [](const Row& r) { return percent(r.value("packing_fraction_error")); }});
  cols.push_back(
      {"corner_err", [](const Row& r) { return percent(r.value("corner_stress_error")); }});
  if (impact) {
    cols.push_back({"e_vs_exact",
                    [](const Row& r) { return percent(r.value("restitution_vs_closed_form")); }});
    cols.push_back({"tc_vs_exact",
                    [](const Row& r) { return percent(r.value("contact_time_vs_closed_form")); }});
    cols.push_back({"energy_drift", [](const Row& r) { return percent(r.value("energy_drift")); }});
  }
  if (averaging) {
    cols.push_back(
        {"frame_s", [](const Row& r) { return short_number(r.value("frame_seconds")); }});
    cols.push_back({"field_err", [](const Row& r) { return percent(r.value("field_error")); }});
  }
  std::vector<std::vector<std::string>> cells;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    std::vector<std::string> line;
    line.push_back(std::to_string(k) + (k == ref ? "*" : ""));
    for (std::size_t c = 1; c < cols.size(); ++c) line.push_back(cols[c].cell(rows[k]));
    cells.push_back(line);
  }
  std::vector<std::size_t> width(cols.size());
  for (std::size_t c = 0; c < cols.size(); ++c) {
    width[c] = cols[c].title.size();
    for (const auto& line : cells) width[c] = std::max(width[c], line[c].size());
  }
  std::ostringstream out;
  const auto put = [&](const std::vector<std::string>& line) {
    for (std::size_t c = 0; c < line.size(); ++c) {
      out << (c ? "  " : "") << line[c] << std::string(width[c] - line[c].size(), ' ');
    }
    out << "\n";
  };
  std::vector<std::string> titles;
  for (const Col& c : cols) titles.push_back(c.title);
  put(titles);
  for (const auto& line : cells) put(line);
  out << "(* the reference row; errors are relative to it, except *_vs_exact: against the closed "
         "forms, energy_drift: against exact conservation)\n";
  return out.str();
}

}  // namespace

// ---- Parsing ---------------------------------------------------------------------------------

bool SweepAxis::averaging() const { return key == "averaging" || starts_with(key, "averaging."); }

std::vector<std::vector<std::size_t>> SweepPlan::combinations() const {
  std::vector<std::vector<std::size_t>> out;
  std::size_t total = 1;
  for (const SweepAxis& a : axes) total *= a.values.size();
  for (std::size_t n = 0; n < total; ++n) {
    std::vector<std::size_t> c(axes.size());
    std::size_t rest = n;
    for (std::size_t a = axes.size(); a-- > 0;) {
      c[a] = rest % axes[a].values.size();
      rest /= axes[a].values.size();
    }
    out.push_back(c);
  }
  return out;
}

std::size_t SweepPlan::reference_row() const {
  std::size_t n = 0;
  for (std::size_t a = 0; a < axes.size(); ++a) n = n * axes[a].values.size() + reference[a];
  return n;
}

std::string SweepPlan::label(const std::vector<std::size_t>& c) const {
  std::string s;
  for (std::size_t a = 0; a < axes.size(); ++a) {
    s += (a ? " " : "") + axes[a].key + "=" + axes[a].values[c[a]];
  }
  return s;
}

std::vector<std::string> split_top_level(const std::string& list) {
  std::vector<std::string> out;
  int depth = 0;
  bool in_string = false, escaped = false;
  std::string part;
  for (const char ch : list) {
    if (in_string) {
      part += ch;
      if (escaped) {
        escaped = false;
      } else if (ch == '\\') {
        escaped = true;
      } else if (ch == '"') {
        in_string = false;
      }
      continue;
    }
    if (ch == '"') in_string = true;
    if (ch == '[' || ch == '{') ++depth;
    if (ch == ']' || ch == '}') --depth;
    if (ch == ',' && depth == 0) {
      out.push_back(trim(part));
      part.clear();
      continue;
    }
    part += ch;
  }
  out.push_back(trim(part));
  return out;
}

SweepPlan parse_sweep_plan(const std::vector<std::string>& varies,
                           const std::vector<std::string>& references) {
  SweepPlan plan;
  const auto split_assignment = [](const std::string& arg, const char* flag) {
    const auto eq = arg.find('=');
    const std::string key = trim(arg.substr(0, eq));
    if (eq == std::string::npos || key.empty()) {
      throw SceneError(key, std::string(flag) + " takes KEY.PATH=VALUES, got '" + arg + "'");
    }
    return std::pair<std::string, std::string>(key, arg.substr(eq + 1));
  };
  if (varies.empty()) throw UsageError("sweep needs at least one --vary KEY.PATH=V1,V2,...");
  for (const std::string& arg : varies) {
    const auto [key, list] = split_assignment(arg, "--vary");
    for (const SweepAxis& a : plan.axes) {
      if (a.key == key) throw SceneError(key, "is varied twice (one --vary per key)");
    }
    SweepAxis axis;
    axis.key = key;
    if (trim(list).empty()) throw SceneError(key, "--vary has an empty list of values");
    axis.values = split_top_level(list);
    std::vector<json> seen;
    for (const std::string& v : axis.values) {
      if (v.empty()) {
        throw SceneError(key, "--vary has an empty value in '" + list + "'");
      }
      const json j = value_json(v);
      if (std::find(seen.begin(), seen.end(), j) != seen.end()) {
        throw SceneError(key, "--vary gives the value " + v + " twice");
      }
      seen.push_back(j);
      if (axis.threads() && !(j.is_number_integer() && j.get<long long>() >= 1)) {
        throw SceneError(key, "value " + v + " is refused: threads must be a whole number >= 1");
      }
    }
    plan.axes.push_back(std::move(axis));
  }
  plan.reference.assign(plan.axes.size(), 0);
  std::set<std::string> referenced;
  for (const std::string& arg : references) {
    const auto [key, value] = split_assignment(arg, "--reference");
    const auto it = std::find_if(plan.axes.begin(), plan.axes.end(),
                                 [&](const SweepAxis& a) { return a.key == key; });
    if (it == plan.axes.end()) {
      throw SceneError(key, "--reference names a key that is not varied (vary it with --vary)");
    }
    if (!referenced.insert(key).second) throw SceneError(key, "--reference given twice");
    const json want = value_json(trim(value));
    std::size_t found = it->values.size();
    for (std::size_t k = 0; k < it->values.size(); ++k) {
      if (value_json(it->values[k]) == want) found = k;
    }
    if (found == it->values.size()) {
      throw SceneError(key, "--reference value " + trim(value) + " is not among its --vary values");
    }
    plan.reference[static_cast<std::size_t>(it - plan.axes.begin())] = found;
  }
  return plan;
}

// ---- Running ---------------------------------------------------------------------------------

SweepResult run_sweep(const SweepOptions& opt) {
  using clock = std::chrono::steady_clock;
  const auto log = [&](const std::string& line) {
    if (opt.log) opt.log(line);
  };
  const SweepPlan plan = parse_sweep_plan(opt.varies, opt.references);
  const auto combos = plan.combinations();
  const std::size_t ref = plan.reference_row();

  // The scene as written plus --set (validated as a whole first, for its own messages), then
  // every combination parsed before anything runs.
  const LoadedScene base_loaded = load_scene_file(opt.scene_path, opt.sets);
  json base;
  {
    std::ifstream in(opt.scene_path, std::ios::binary);
    base = json::parse(in);
    for (const std::string& s : opt.sets) apply_set(base, s);
  }
  const std::string base_dir = fs::path(opt.scene_path).parent_path().string();
  std::vector<json> combo_json;
  std::vector<LoadedScene> combo_scene;
  for (const auto& c : combos) {
    json j = base;
    for (std::size_t a = 0; a < plan.axes.size(); ++a) {
      const SweepAxis& axis = plan.axes[a];
      if (axis.threads()) continue;
      const std::string& v = axis.values[c[a]];
      try {
        apply_set(j, axis.key + "=" + v);
      } catch (const SceneError& e) {
        throw SceneError(axis.key, "value " + v + " is refused (" + e.what() + ")");
      }
    }
    try {
      combo_scene.push_back(parse_scene(j, base_dir));
    } catch (const SceneError& e) {
      // Blame the varied key the error is about, else name the whole combination.
      for (std::size_t a = 0; a < plan.axes.size(); ++a) {
        const std::string& k = plan.axes[a].key;
        if (e.key_path == k || starts_with(e.key_path, k + ".")) {
          throw SceneError(k,
                           "value " + plan.axes[a].values[c[a]] + " is refused (" + e.what() + ")");
        }
      }
      throw SceneError(e.key_path, "with " + plan.label(c) + ": " + e.reason);
    }
    combo_json.push_back(std::move(j));
  }
  const bool any_averaging = std::any_of(plan.axes.begin(), plan.axes.end(),
                                         [](const SweepAxis& a) { return a.averaging(); });
  const bool only_averaging = std::all_of(plan.axes.begin(), plan.axes.end(),
                                          [](const SweepAxis& a) { return a.averaging(); });
  const bool impact = std::any_of(plan.axes.begin(), plan.axes.end(),
                                  [](const SweepAxis& a) { return impact_knob(a.key); });
  std::vector<EngineAnswer> averaging_of(combos.size());
  for (std::size_t n = 0; n < combos.size(); ++n) {
    EngineCall q;
    q.what = EngineCall::What::AveragingOf;
    q.scene = &combo_scene[n];
    averaging_of[n] = engine(q);
    if (any_averaging && averaging_of[n].times.empty()) {
      throw SceneError("averaging.times",
                       "is empty" +
                           std::string(combos.size() > 1 ? " with " + plan.label(combos[n]) : "") +
                           ": varying averaging keys needs frames to compare (e.g. --set "
                           "averaging.times=[10,20,30])");
    }
  }

  // The output directory: new, empty, or an earlier sweep's.
  SweepResult result;
  result.out_dir =
      opt.out_dir.empty() ? (fs::path("sweeps") / base_loaded.scene.name).string() : opt.out_dir;
  const fs::path out(result.out_dir);
  if (fs::exists(out)) {
    if (!fs::is_directory(out))
      throw UsageError("--out " + result.out_dir + ": exists and is not a directory");
    if (!fs::is_empty(out) && !fs::exists(out / "sweep.json")) {
      throw UsageError("--out " + result.out_dir +
                       ": exists and is not an earlier sweep's directory (no sweep.json); "
                       "give another --out");
    }
    fs::remove_all(out / "runs");
    for (const char* f : {"sweep.csv", "pareto.png", "sweep.json"}) fs::remove(out / f);
  }
  fs::create_directories(out / "runs");
  result.csv_path = (out / "sweep.csv").string();
  result.png_path = (out / "pareto.png").string();
  result.json_path = (out / "sweep.json").string();
  // Written now, so that the directory of a sweep killed half way is known as a sweep's.
  write_json_file(result.json_path,
                  {{"scene", fs::absolute(opt.scene_path).string()}, {"state", "running"}});
  result.reference_row = ref;

  // Groups: one simulation per combination of the keys not under averaging (threads included).
  std::vector<Row> rows(combos.size());
  std::vector<Group> groups;
  {
    std::map<std::vector<std::size_t>, std::size_t> index;
    for (std::size_t n = 0; n < combos.size(); ++n) {
      std::vector<std::size_t> key;
      for (std::size_t a = 0; a < plan.axes.size(); ++a) {
        key.push_back(plan.axes[a].averaging() ? 0 : combos[n][a]);
      }
      auto [it, fresh] = index.emplace(key, groups.size());
      if (fresh) groups.emplace_back();
      groups[it->second].rows.push_back(n);
      rows[n].combination = combos[n];
      rows[n].group = it->second;
    }
  }
  for (std::size_t g = 0; g < groups.size(); ++g) {
    Group& G = groups[g];
    const std::size_t first = G.rows.front();
    G.threads = opt.threads;
    for (std::size_t a = 0; a < plan.axes.size(); ++a) {
      if (plan.axes[a].threads()) G.threads = std::stoi(plan.axes[a].values[combos[first][a]]);
    }
    G.run_dir = (fs::path("runs") / numbered(g)).string();
    G.replayed = any_averaging;
    if (!G.replayed) {
      G.scene = combo_scene[first];
      continue;
    }
    // The shared simulation: no in-run averaging, and snapshots every replay can use.
    json j = combo_json[first];
    double finest = INFINITY;
    bool contacts = false;
    for (const std::size_t n : G.rows) {
      finest = std::min(finest, averaging_of[n].sample_interval);
      contacts |= averaging_of[n].needs_contacts;
    }
    const Scene& s = combo_scene[first].scene;
    const auto override_with = [&](const std::string& key, const json& value,
                                   const std::string& was) {
      apply_set(j, key + "=" + value.dump());
      G.overrides.push_back(key + "=" + value.dump() + " (scene: " + was + ")");
    };
    if (s.output.snapshot_interval <= 0 || s.output.snapshot_interval > finest * (1 + 1e-9)) {
      override_with("output.snapshot_interval", finest, format_number(s.output.snapshot_interval));
    }
    if (contacts && !s.output.contacts) override_with("output.contacts", true, "false");
    override_with("averaging.times", json::array(),
                  json(averaging_of[first].times).dump() + "; the averaging is replayed per row");
    // No in-run frames of averaging.every either (the rows compare the frames at times).
    if (s.averaging.every > 0) {
      override_with("averaging.every", nullptr, format_number(s.averaging.every));
    }
    G.scene = parse_scene(j, base_dir);
  }

  // The reference row's frames are needed by every averaging row: rows run in order, and the
  // field comparison is made once all have run.
  std::map<std::tuple<double, double, double, double, bool, double, double>,
           std::pair<ImpactCheck, EnergyDriftCheck>>
      checks;
  log("sweep: " + std::to_string(combos.size()) + " combination" + (combos.size() == 1 ? "" : "s") +
      " in " + std::to_string(groups.size()) + " simulation" + (groups.size() == 1 ? "" : "s") +
      "; reference row " + std::to_string(ref) + ": " + plan.label(combos[ref]) + "; into " +
      result.out_dir + " (load average " + short_number(load_average()) + ")");
  json groups_json = json::array();
  bool stopped = false;
  const auto t_start = std::chrono::system_clock::now();
  const double load_start = load_average();
  for (std::size_t g = 0; g < groups.size() && !stopped; ++g) {
    Group& G = groups[g];
    const std::size_t first = G.rows.front();
    const std::string counter = std::to_string(first + 1) + "/" + std::to_string(combos.size());
    std::string what;
    if (G.replayed) {
      what = "sweep: simulation " + std::to_string(g + 1) + "/" + std::to_string(groups.size()) +
             " for rows";
      for (const std::size_t n : G.rows) what += " " + std::to_string(n);
      what += " into " + (out / G.run_dir).string();
      if (!G.overrides.empty()) {
        what += " with";
        for (const std::string& o : G.overrides) what += " " + o + ";";
        what.pop_back();
      }
    } else {
      what = "sweep: " + counter + " " + plan.label(combos[first]) + ": simulating into " +
             (out / G.run_dir).string();
    }
    log(what);
    groups_json.push_back({{"run_dir", G.run_dir},
                           {"rows", G.rows},
                           {"overrides", G.overrides},
                           {"threads", G.threads}});
    const std::string prefix = G.replayed ? "sweep: simulation " + std::to_string(g + 1) + "/" +
                                                std::to_string(groups.size())
                                          : "sweep: " + counter + " " + plan.label(combos[first]);
    int last_tenth = -1;
    EngineCall call;
    call.what = EngineCall::What::Simulate;
    call.scene = &G.scene;
    call.out_dir = (out / G.run_dir).string();
    call.threads = G.threads;
    call.stop = opt.stop;
    call.on_status = [&](const RunStatus& st) {
      const int tenth = static_cast<int>(std::floor(st.progress * 10));
      if (tenth <= last_tenth || st.state != RunState::Running) return;
      last_tenth = tenth;
      char line[200];
      std::snprintf(line, sizeof line, "  %3d%%  %s  t=%.2f  discharged %lld  %.2fM p-steps/s",
                    10 * tenth, st.stage.c_str(), st.time, static_cast<long long>(st.discharged),
                    st.particle_steps_per_s / 1e6);
      log(prefix + line);
    };
    Row sim_row;
    std::string state, error;
    const auto t0 = clock::now();
    try {
      const EngineAnswer a = engine(call);
      state = std::string(to_string(a.status.state));
      error = a.status.error;
      if (state == "finished") simulation_metrics(G.scene, a.status, out / G.run_dir, sim_row);
      if (!G.replayed) {
        const json& av =
            a.status.extra.contains("averaging") ? a.status.extra["averaging"] : json();
        if (av.is_object() && av.value("frames_written", 0) > 0) {
          sim_row.v["frame_seconds"] =
              av.value("busy_seconds", kNaN) / av.value("frames_written", 1);
        }
      }
    } catch (const std::exception& e) {
      state = "failed";
      error = e.what();
    }
    const double seconds = std::chrono::duration<double>(clock::now() - t0).count();
    if (state == "stopped") stopped = true;
    log(prefix + ": " + state + " in " + short_number(seconds) + " s" +
        (error.empty() ? "" : ": " + error));
    for (const std::size_t n : G.rows) {
      Row& r = rows[n];
      r.v = sim_row.v;
      r.state = state;
      r.error = error;
      r.run_dir = G.run_dir;
      r.v["load_average"] = load_average();
      if (!G.replayed && state == "finished" && fs::exists(out / G.run_dir / "fields.h5")) {
        r.fields = (fs::path(G.run_dir) / "fields.h5").string();
      }
    }
    if (state != "finished" || !G.replayed) continue;
    for (const std::size_t n : G.rows) {
      if (opt.stop && opt.stop->load()) {
        stopped = true;
        break;
      }
      Row& r = rows[n];
      const fs::path rel = fs::path(G.run_dir) / "averaging" / numbered(n);
      EngineCall rc;
      rc.what = EngineCall::What::Replay;
      rc.run_dir = (out / G.run_dir).string();
      rc.out_dir = (out / rel).string();
      rc.stop = opt.stop;
      rc.sets.push_back("averaging.times=" + json(averaging_of[n].times).dump());
      for (std::size_t a = 0; a < plan.axes.size(); ++a) {
        if (plan.axes[a].averaging()) {
          rc.sets.push_back(plan.axes[a].key + "=" + plan.axes[a].values[combos[n][a]]);
        }
      }
      const std::string p = "sweep: " + std::to_string(n + 1) + "/" +
                            std::to_string(combos.size()) + " " + plan.label(combos[n]);
      log(p + ": replaying the averaging over " + (out / G.run_dir).string());
      const auto r0 = clock::now();
      try {
        const EngineAnswer a = engine(rc);
        const double sec = std::chrono::duration<double>(clock::now() - r0).count();
        r.v["averaging_seconds"] = sec;
        r.v["wall_seconds"] = r.value("simulation_seconds") + sec;
        if (a.frames_written > 0) r.v["frame_seconds"] = sec / a.frames_written;
        r.fields = (rel / "fields.h5").string();
        if (a.stopped) {
          r.state = "stopped";
          stopped = true;
        }
        log(p + ": " + std::to_string(a.frames_written) + " frames in " + short_number(sec) + " s");
      } catch (const std::exception& e) {
        r.state = "failed";
        r.error = e.what();
        log(p + ": failed: " + r.error);
      }
      r.v["load_average"] = load_average();
    }
  }

  // Metrics from fields.h5 and the contact checks.
  std::vector<FramesRead> frames(rows.size());
  for (std::size_t n = 0; n < rows.size(); ++n) {
    Row& r = rows[n];
    if (r.state != "finished" && r.state != "stopped") continue;
    if (!r.fields.empty()) {
      try {
        frames[n] = read_frames(out / r.fields);
      } catch (const std::exception& e) {
        log("sweep: row " + std::to_string(n) + ": cannot read " + r.fields + ": " + e.what());
      }
      r.v["frames"] = static_cast<double>(frames[n].frames.size());
      const Scene& s = combo_scene[n].scene;
      if (s.hopper && !frames[n].frames.empty()) {
        const double R = s.hopper->diameter / 2;
        std::vector<double> tzz;
        for (const FieldFrame& f : frames[n].frames) {
          tzz.push_back(probe_value(f, ProbeQuantity::StressZZ, std::max(0.0, R - 1.5), 1.5));
        }
        r.v["corner_stress"] = mean_of(tzz);
      }
    }
  }
  for (std::size_t n = 0; n < rows.size() && impact; ++n) {
    Row& r = rows[n];
    if (r.state == "not_run") continue;
    const Scene& s = combo_scene[n].scene;
    const double d = smallest_diameter(s);
    const auto key =
        std::make_tuple(s.material.youngs_modulus, s.material.poisson_ratio, s.material.density,
                        s.material.normal_damping, s.effects.normal_damping, s.time_step, d);
    auto it = checks.find(key);
    if (it == checks.end()) {
      it = checks
               .emplace(key, std::make_pair(head_on_impact(s.material, s.effects.normal_damping,
                                                           s.time_step, d, 1.0),
                                            elastic_box_energy_drift(s.material, s.time_step)))
               .first;
    }
    const ImpactCheck& ic = it->second.first;
    const EnergyDriftCheck& ec = it->second.second;
    if (ic.ok) {
      r.v["restitution"] = ic.restitution;
      r.v["contact_time"] = ic.contact_time;
      r.v["restitution_vs_closed_form"] = ic.restitution / ic.restitution_closed_form - 1;
      r.v["contact_time_vs_closed_form"] = ic.contact_time / ic.contact_time_closed_form - 1;
    }
    if (ec.ok) r.v["energy_drift"] = ec.drift;
  }
  // Field errors at the probes against the reference row's frames.
  std::vector<std::string> field_values, field_errors;
  if (any_averaging && !frames[ref].frames.empty() && combo_scene[ref].scene.hopper) {
    const std::vector<ProbePoint> probes =
        hopper_probe_points(combo_scene[ref].scene.hopper->diameter);
    const std::vector<double>& times = frames[ref].times;
    for (const ProbeQuantity q : kFieldQuantities) {
      double scale = 0;
      for (const ProbePoint& p : probes) {
        const double s = rms_of(probe_series(frames[ref], times, q, p));
        if (std::isfinite(s)) scale = std::max(scale, s);
      }
      for (const ProbePoint& p : probes) {
        const std::string name = std::string(probe_quantity_name(q)) + "_" + p.name;
        field_values.push_back(name);
        field_errors.push_back(name + "_bias");
        field_errors.push_back(name + "_noise");
        const std::vector<double> reference = probe_series(frames[ref], times, q, p);
        for (std::size_t n = 0; n < rows.size(); ++n) {
          if (frames[n].frames.empty()) continue;
          const std::vector<double> mine = probe_series(frames[n], times, q, p);
          rows[n].v[name] = mean_of(mine);
          const FrameDifference d = compare_frames(mine, reference, scale);
          rows[n].v[name + "_bias"] = d.bias;
          rows[n].v[name + "_noise"] = d.noise;
          if (std::isfinite(d.rms)) {
            const double prev = rows[n].value("field_error");
            rows[n].v["field_error"] = std::isfinite(prev) ? std::max(prev, d.rms) : d.rms;
          }
        }
      }
    }
  } else if (any_averaging) {
    log("sweep: no field errors: the reference row has no frames");
  }

  // Errors against the reference row; a metric the reference lacks has none, and is said.
  for (const char* m : {"discharge_rate", "packing_fraction", "corner_stress"}) {
    if (rows[ref].state == "finished" && !std::isfinite(rows[ref].value(m)) &&
        std::any_of(rows.begin(), rows.end(),
                    [&](const Row& r) { return std::isfinite(r.value(m)); })) {
      log(std::string("sweep: the reference row has no ") + m +
          (std::string(m) == "discharge_rate" ? " (its run did not get past 60 % discharged)"
                                              : "") +
          ", so no row has " + m + "_error");
    }
  }
  std::vector<std::string> metrics = {"packing_fraction", "bed_height",  "discharge_rate",
                                      "corner_stress",    "restitution", "contact_time"};
  metrics.insert(metrics.end(), field_values.begin(), field_values.end());
  for (const std::string& m : metrics) {
    const double v_ref = rows[ref].value(m);
    for (Row& r : rows) {
      const double v = r.value(m);
      if (!std::isfinite(v) || !std::isfinite(v_ref)) continue;
      if (v_ref != 0) {
        r.v[m + "_error"] = (v - v_ref) / std::abs(v_ref);
      } else if (v == 0) {
        r.v[m + "_error"] = 0;
      }
    }
  }

  // The columns: the SPEC's first, then those any row has a value for.
  std::vector<ColumnSpec> columns;
  for (const SweepAxis& a : plan.axes) columns.push_back({a.key, ColumnSpec::Key});
  for (const char* c : {"wall_seconds", "particle_steps_per_s"})
    columns.push_back({c, ColumnSpec::Cost});
  for (const char* c : {"packing_fraction", "bed_height", "discharge_rate"}) {
    columns.push_back({c, ColumnSpec::Metric});
  }
  const auto any_value = [&](const std::string& c) {
    return std::any_of(rows.begin(), rows.end(),
                       [&](const Row& r) { return std::isfinite(r.value(c)); });
  };
  for (std::size_t k = 3; k < metrics.size(); ++k) {
    if (any_value(metrics[k])) columns.push_back({metrics[k], ColumnSpec::Metric});
  }
  for (std::size_t k = 0; k < metrics.size(); ++k) {
    if (k < 3 || any_value(metrics[k]))
      columns.push_back({metrics[k] + "_error", ColumnSpec::MetricError});
  }
  std::vector<std::string> error_metrics = {"restitution_vs_closed_form",
                                            "contact_time_vs_closed_form", "energy_drift"};
  error_metrics.insert(error_metrics.end(), field_errors.begin(), field_errors.end());
  error_metrics.push_back("field_error");
  for (const std::string& c : error_metrics) {
    if (any_value(c)) columns.push_back({c, ColumnSpec::ErrorMetric});
  }
  for (const char* c :
       {"simulation_seconds", "averaging_seconds", "frame_seconds", "frames", "beverloo_rate",
        "discharge_fit_from", "discharge_fit_to", "load_average"}) {
    if (any_value(c)) columns.push_back({c, ColumnSpec::Info});
  }
  for (const char* c : {"state", "run_dir", "fields", "error"})
    columns.push_back({c, ColumnSpec::Text});

  // sweep.csv
  for (const ColumnSpec& c : columns) result.header.push_back(c.name);
  for (std::size_t n = 0; n < rows.size(); ++n) {
    const Row& r = rows[n];
    std::vector<std::string> line;
    for (std::size_t k = 0; k < columns.size(); ++k) {
      const ColumnSpec& c = columns[k];
      if (c.kind == ColumnSpec::Key) {
        line.push_back(plan.axes[k].values[r.combination[k]]);
      } else if (c.kind == ColumnSpec::Text) {
        line.push_back(c.name == "state"     ? r.state
                       : c.name == "run_dir" ? r.run_dir
                       : c.name == "fields"  ? r.fields
                                             : r.error);
      } else {
        line.push_back(format_number(r.value(c.name)));
      }
    }
    result.rows.push_back(line);
    if (r.state != "finished") ++result.failed;
  }
  {
    std::ofstream csv(result.csv_path, std::ios::binary);
    const auto put = [&](const std::vector<std::string>& line) {
      for (std::size_t k = 0; k < line.size(); ++k) csv << (k ? "," : "") << csv_field(line[k]);
      csv << "\n";
    };
    put(result.header);
    for (const auto& line : result.rows) put(line);
    if (!csv) throw std::runtime_error(result.csv_path + ": cannot write");
  }

  // pareto.png
  {
    ParetoInput in;
    // Points labelled with their values only, in the order of the keys the title names.
    in.title = "hopper sweep of " + base_loaded.scene.name + ", points labelled ";
    if (plan.axes.size() > 1) in.title += "(";
    for (std::size_t a = 0; a < plan.axes.size(); ++a)
      in.title += (a ? ", " : "") + plan.axes[a].key;
    if (plan.axes.size() > 1) in.title += ")";
    const std::string x = only_averaging ? "frame_seconds" : "wall_seconds";
    in.x_title = only_averaging ? "averaging wall time per frame [s]" : "wall time [s]";
    for (std::size_t n = 0; n < rows.size(); ++n) {
      in.cost.push_back(rows[n].value(x));
      std::string label;
      for (std::size_t a = 0; a < plan.axes.size(); ++a) {
        label += (a ? ", " : "") + plan.axes[a].values[rows[n].combination[a]];
      }
      in.labels.push_back(label);
    }
    in.reference = static_cast<int>(ref);
    std::vector<std::string> plotted = {"discharge_rate_error", "packing_fraction_error",
                                        "corner_stress_error"};
    if (impact) {
      plotted.insert(plotted.end(),
                     {"restitution_vs_closed_form", "contact_time_vs_closed_form", "energy_drift"});
    }
    if (any_averaging) plotted.push_back("field_error");
    for (const std::string& name : plotted) {
      // The closed-form and energy errors are not relative to the reference row: drawn on it too.
      ParetoSeries s{
          name, {}, name.find("_vs_closed_form") == std::string::npos && name != "energy_drift"};
      bool some = false;
      for (const Row& r : rows) {
        const double v = r.value(name);
        s.error.push_back(v);
        some |= std::isfinite(v) && v != 0;
      }
      if (some) in.series.push_back(std::move(s));
    }
    ImageOptions io;
    io.width = opt.image_width;
    io.height = opt.image_height;
    try {
      write_png(render_pareto(in, io), result.png_path);
    } catch (const std::exception& e) {
      log(std::string("sweep: pareto.png not drawn: ") + e.what());
    }
  }

  // sweep.json
  {
    json j;
    j["scene"] = fs::absolute(opt.scene_path).string();
    j["sets"] = opt.sets;
    json axes = json::array();
    for (std::size_t a = 0; a < plan.axes.size(); ++a) {
      axes.push_back({{"key", plan.axes[a].key},
                      {"values", plan.axes[a].values},
                      {"reference", plan.axes[a].values[plan.reference[a]]},
                      {"averaging", plan.axes[a].averaging()}});
    }
    j["vary"] = axes;
    j["reference_row"] = ref;
    j["threads"] = opt.threads;
    j["simulations"] = groups_json;
    j["load_average"] = {{"start", load_start}, {"end", load_average()}};
    const auto stamp = [](std::chrono::system_clock::time_point t) {
      const std::time_t tt = std::chrono::system_clock::to_time_t(t);
      char b[32];
      std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&tt));
      return std::string(b);
    };
    j["started"] = stamp(t_start);
    j["finished"] = stamp(std::chrono::system_clock::now());
    json rj = json::array();
    for (std::size_t n = 0; n < rows.size(); ++n) {
      json row;
      for (std::size_t k = 0; k < columns.size(); ++k) {
        const std::string& f = result.rows[n][k];
        if (columns[k].kind == ColumnSpec::Key) {
          row[columns[k].name] = value_json(f);
        } else if (columns[k].kind == ColumnSpec::Text) {
          row[columns[k].name] = f;
        } else {
          row[columns[k].name] = f.empty() ? json() : json(std::stod(f));
        }
      }
      rj.push_back(row);
    }
    j["rows"] = rj;
    j["state"] = stopped ? "stopped" : "finished";
    write_json_file(result.json_path, j);
  }
  result.simulations = groups.size();
  result.stopped = stopped;
  result.table = make_table(plan, rows, ref, impact, any_averaging);
  return result;
}

}  // namespace hopper
