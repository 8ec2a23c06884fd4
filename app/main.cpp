// hopper: the command line (SPEC.md "Command line").
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <functional>
#include <unistd.h>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <thread>

#include "app/bench.hpp"
#include "app/chart.hpp"
#include "app/cli.hpp"
#include "app/progress.hpp"
#include "run/estimate.hpp"
#include "run/run.hpp"
#include "run/probe.hpp"
#include "run/replay.hpp"
#include "app/sweep.hpp"
#include "io/scene_json.hpp"
#include "server/http_server.hpp"
#include "sim/simulation.hpp"
#include "sim/sources.hpp"

#ifndef HOPPER_SCENES_DIR
#define HOPPER_SCENES_DIR "scenes"
#endif
#ifndef HOPPER_WEB_DIR
#define HOPPER_WEB_DIR "web_static"
#endif

namespace {

const char* const kSpinCount = "10000";

const char* kUsage =
    "usage:\n"
    "  hopper run SCENE.json [--out DIR] [--set KEY.PATH=VALUE]... [--threads K]\n"
    "  hopper resume RUN_DIR [--threads K]\n"
    "  hopper validate SCENE.json [--set KEY.PATH=VALUE]... [--json]\n"
    "  hopper bench [SCENE.json] [--steps N] [--threads K] [--repeat R] [--effects] [--averaging]\n"
    "               [--settled SNAPSHOTS.h5] [--save-settled FILE.h5] [--set ...]\n"
    "  hopper average RUN_DIR [--set averaging.KEY=VALUE]... [--out DIR]\n"
    "  hopper probe RUN_DIR --r R --z Z\n"
    "  hopper chart SPEC.json --out FILE.png [--width W] [--height H]   (a line chart: README)\n"
    "  hopper sweep SCENE.json --vary KEY.PATH=V1,V2,... [--vary ...] [--reference KEY.PATH=V]...\n"
    "               [--out DIR] [--threads K] [--set KEY.PATH=VALUE]...   (hopper sweep --help)\n"
    "  hopper serve [--host H] [--port P] [--data DIR] [--max-concurrent N] [--max-queued N]\n"
    "               [--max-runs N] [--max-particles N] [--max-body BYTES] [--threads K]\n"
    "               [--max-work S] [--max-output-bytes B] [--max-stop-latency S]\n"
    "               [--min-free-bytes B]\n"
    "               [--scenes DIR] [--web DIR] [--http-threads N] [--start PRESET]\n"
    "               [--token T (or HOPPER_TOKEN)] [--resume]\n"
    "exit codes: 0 done, 1 stopped or an input/output failure, 2 invalid scene or usage,\n"
    "  3 numerical failure\n";

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }

int cmd_validate(const hopper::Args& a) {
  if (a.positional.size() != 1) throw hopper::UsageError("validate takes one SCENE.json");
  const hopper::LoadedScene s = hopper::load_scene_file(a.positional[0], a.sets);
  // Build the particles too: a fill that cannot be placed is a scene error.
  nlohmann::json out = s.resolved;
  hopper::Simulation sim(s.scene, 1);
  nlohmann::json chosen = nlohmann::json::object();
  // The terms each contact loop is compiled with: "<model>_normal" for every normal model.
  const auto terms = [](const hopper::Effects& e) {
    nlohmann::json t = {{"normal_damping", e.normal_damping},
                        {"mindlin_tangential", e.friction},
                        {"tangential_damping", e.tangential_damping},
                        {"rolling_friction", e.rolling}};
    for (std::size_t k = 0; k < hopper::kNormalModelNames.size(); ++k) {
      t[std::string(hopper::kNormalModelNames[k]) + "_normal"] = e.normal == static_cast<int>(k);
    }
    return t;
  };
  chosen["pairs"] = terms(sim.pair_effects());
  nlohmann::json walls = nlohmann::json::array();
  for (std::size_t w = 0; w < sim.walls().size(); ++w) walls.push_back(terms(sim.wall_effects(w)));
  chosen["walls"] = walls;
  chosen["gravity"] = s.scene.effects.gravity;
  out["contact_loops"] = chosen;
  out["particle_count"] = sim.particles().size();
  // What it will cost (run/estimate.hpp): on stdout in the JSON, for a person on stderr.
  const hopper::CostEstimate estimate = hopper::estimate_cost(s.scene);
  out["estimate"] = hopper::to_json(estimate);
  std::cerr << hopper::describe(estimate);
  if (a.has("json")) {
    std::cout << out["estimate"].dump(2) << "\n";
    return 0;
  }
  out["safe_time_step"] = sim.safe_time_step();
  if (s.scene.time_step > sim.safe_time_step()) {
    out["warnings"] = {"time_step " + std::to_string(s.scene.time_step) +
                       " is above the safe time step " + std::to_string(sim.safe_time_step())};
  }
  std::cout << out.dump(2) << "\n";
  return 0;
}

// A run in this process, its progress on stderr, until it ends or SIGINT/SIGTERM stops it (a
// stopped run keeps a checkpoint: `hopper resume` continues it). The exit code by SPEC.md.
int run_with_progress(const char* command, hopper::RunOptions opt,
                      const std::function<hopper::RunStatus(const hopper::RunOptions&)>& run) {
  opt.stop = &g_stop;
  hopper::ProgressReporter progress;
  bool packing_shown = false, waiting_shown = false;
  opt.on_status = [&](const hopper::RunStatus& st) {
    if (!waiting_shown && st.extra.contains("averaging") &&
        st.extra["averaging"].value("waiting", false)) {
      waiting_shown = true;
      progress.note("the simulation waits for the averaging thread (its queue is full)");
    }
    progress.update(st.progress, st.stage, st.time, st.particles, st.discharged,
                    st.particle_steps_per_s);
    if (!packing_shown && st.extra.contains("packing")) {
      packing_shown = true;
      const auto& p = st.extra["packing"];
      progress.note("settled bed at t=" + std::to_string(p["time"].get<double>()) + ": height " +
                    std::to_string(p["bed_height"].get<double>()) + " d (top " +
                    std::to_string(p["top"].get<double>()) + " d), packing fraction " +
                    std::to_string(p["packing_fraction"].get<double>()));
    }
  };
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  const hopper::RunStatus st = run(opt);
  progress.finish();
  if (st.state == hopper::RunState::Failed) {
    std::cerr << "hopper " << command << ": " << st.error << "\n";
    return hopper::exit_code(st.failure.value_or(hopper::FailureKind::InputOutput));
  }
  std::cerr << "hopper " << command << ": " << st.state << " at t=" << st.time << ", "
            << st.particles << " particles, " << st.discharged << " discharged; output in "
            << opt.out_dir << "\n";
  if (st.state == hopper::RunState::Stopped) {
    std::cerr << "hopper " << command << ": continue it with: hopper resume " << opt.out_dir
              << "\n";
  }
  if (st.extra.contains("averaging")) {
    const auto& av = st.extra["averaging"];
    std::cerr << "hopper " << command << ": fields.h5: " << av.value("frames_written", 0)
              << " of " << av.value("frames_requested", 0) << " frames";
    if (av.value("wait_seconds", 0.0) > 0) {
      std::cerr << " (the simulation waited " << av.value("wait_seconds", 0.0)
                << " s for the averaging)";
    }
    std::cerr << "\n";
  }
  return st.state == hopper::RunState::Finished ? 0 : 1;
}

int cmd_run(const hopper::Args& a) {
  if (a.positional.size() != 1) throw hopper::UsageError("run takes one SCENE.json");
  const hopper::LoadedScene s = hopper::load_scene_file(a.positional[0], a.sets);
  hopper::RunOptions opt;
  opt.out_dir = a.get("out", (std::filesystem::path("runs") / s.scene.name).string());
  opt.threads = static_cast<int>(a.get_int("threads", 0));
  return run_with_progress("run", opt, [&](const hopper::RunOptions& o) {
    return hopper::run_scene(s, o);
  });
}

// Continues a run that ended early from its checkpoint, to the result of the run never
// interrupted.
int cmd_resume(const hopper::Args& a) {
  if (a.positional.size() != 1) throw hopper::UsageError("resume takes one RUN_DIR");
  if (!a.sets.empty()) throw hopper::UsageError("resume continues the run as it was: no --set");
  hopper::RunOptions opt;
  opt.out_dir = a.positional[0];
  opt.threads = static_cast<int>(a.get_int("threads", 0));
  return run_with_progress("resume", opt, hopper::resume_run);
}

// Replays the averaging of a finished run over its stored snapshots into DIR/fields.h5.
int cmd_average(const hopper::Args& a) {
  if (a.positional.size() != 1) throw hopper::UsageError("average takes one RUN_DIR");
  hopper::AverageOptions opt;
  opt.run_dir = a.positional[0];
  opt.out_dir = a.get("out", "");
  opt.sets = a.sets;
  opt.stop = &g_stop;
  opt.note = [](const std::string& line) { std::cerr << "hopper average: " << line << "\n"; };
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  const hopper::AverageResult r = hopper::average_run(opt);
  std::cerr << "hopper average: " << (r.stopped ? "stopped; " : "") << r.frames_written << " frame"
            << (r.frames_written == 1 ? "" : "s") << " written";
  if (r.frames_incomplete > 0) std::cerr << " (" << r.frames_incomplete << " incomplete)";
  if (r.frames_skipped > 0) {
    std::cerr << ", " << r.frames_skipped << " skipped (no stored snapshot in their window)";
  }
  std::cerr << " from " << r.snapshots_used << " snapshots to " << r.fields_path << "\n";
  return r.stopped ? 1 : 0;
}

// The fields at the grid point nearest (R, Z) for every stored frame, as JSON on stdout
// (run/probe.hpp). Exit 2 for an r or z that is not a number or off the grid, 1 without
// fields.h5.
int cmd_probe(const hopper::Args& a) {
  if (a.positional.size() != 1) throw hopper::UsageError("probe takes one RUN_DIR");
  for (const char* flag : {"r", "z"}) {
    if (!a.has(flag)) throw hopper::UsageError(std::string("probe needs --") + flag);
  }
  const std::string& dir = a.positional[0];
  if (!std::filesystem::is_directory(dir)) {
    std::cerr << "hopper probe: " << dir << ": not a run directory (no such directory)\n";
    return 1;
  }
  try {
    const double r = hopper::parse_probe_coordinate("r", a.get("r", ""));
    const double z = hopper::parse_probe_coordinate("z", a.get("z", ""));
    std::cout << hopper::probe_run(dir, r, z).dump(2) << "\n";
  } catch (const hopper::Failure& e) {
    std::cerr << "hopper probe: " << e.what() << "\n";
    return hopper::exit_code(e.kind);
  }
  return 0;
}

// A line chart from a JSON spec (app/chart.hpp); exit 2 for a bad spec, 1 for a file.
int cmd_chart(const hopper::Args& a) {
  if (a.positional.size() != 1) throw hopper::UsageError("chart takes one SPEC.json");
  if (!a.has("out")) throw hopper::UsageError("chart needs --out FILE.png");
  const long long w = a.get_int("width", 1200), h = a.get_int("height", 520);
  if (w < 16 || w > 8192 || h < 16 || h > 8192) {
    throw hopper::UsageError("--width and --height must be in [16, 8192]");
  }
  try {
    hopper::draw_chart_file(a.positional[0], a.get("out", ""), static_cast<int>(w),
                            static_cast<int>(h));
  } catch (const std::invalid_argument& e) {
    std::cerr << "hopper chart: " << a.positional[0] << ": " << e.what() << "\n";
    return 2;
  }
  return 0;
}

// Runs the scene once per combination of the varied values (app/sweep.hpp); the table on
// stdout, progress on stderr.
int cmd_sweep(const hopper::Args& a) {
  if (a.has("help")) {
    std::cout << hopper::kSweepHelp;
    return 0;
  }
  if (a.positional.size() != 1) throw hopper::UsageError("sweep takes one SCENE.json");
  hopper::SweepOptions opt;
  opt.scene_path = a.positional[0];
  opt.sets = a.sets;
  opt.varies = a.all("vary");
  opt.references = a.all("reference");
  opt.out_dir = a.get("out", "");
  opt.threads = static_cast<int>(a.get_int("threads", 0));
  if (opt.threads < 0) throw hopper::UsageError("--threads must be >= 0");
  opt.stop = &g_stop;
  opt.log = [](const std::string& line) { std::cerr << line << "\n"; };
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  hopper::SweepResult r;
  try {
    r = hopper::run_sweep(opt);
  } catch (const hopper::SceneError& e) {
    std::cerr << "hopper sweep: " << e.what() << "\n";
    return 2;
  }
  std::cout << r.table;
  std::cerr << "hopper sweep: " << r.rows.size() << " rows (" << r.failed << " not finished) from "
            << r.simulations << " simulation" << (r.simulations == 1 ? "" : "s") << "; "
            << r.csv_path << ", " << r.png_path << "\n";
  return r.stopped ? 1 : 0;
}

// An address only this machine reaches: localhost, 127.0.0.0/8, ::1.
bool is_loopback(const std::string& host) {
  return host == "localhost" || host == "::1" || host == "[::1]" || host.rfind("127.", 0) == 0;
}

// The HTTP service until SIGINT/SIGTERM; then every run is stopped and its files closed.
int cmd_serve(const hopper::Args& a) {
  if (!a.positional.empty()) throw hopper::UsageError("serve takes no positional arguments");
  const auto bounded = [&](const char* flag, long long def, long long lo, long long hi) {
    const long long v = a.get_int(flag, def);
    if (v < lo || v > hi) {
      throw hopper::UsageError(std::string("--") + flag + " must be in [" + std::to_string(lo) +
                               ", " + std::to_string(hi) + "], got " + std::to_string(v));
    }
    return v;
  };
  hopper::server::ServerOptions opt;
  opt.host = a.get("host", "127.0.0.1");
  opt.port = static_cast<int>(bounded("port", 8080, 0, 65535));
  opt.web_dir = a.get("web", HOPPER_WEB_DIR);
  opt.max_body = static_cast<std::size_t>(bounded("max-body", 1 << 20, 1024, 1LL << 30));
  opt.http_threads = static_cast<int>(bounded("http-threads", 64, 2, 1024));
  opt.runs.data_dir = a.get("data", "runs");
  opt.runs.scenes_dir = a.get("scenes", HOPPER_SCENES_DIR);
  opt.runs.max_concurrent = static_cast<int>(bounded("max-concurrent", 1, 1, 64));
  opt.runs.max_queued = static_cast<int>(bounded("max-queued", 16, 0, 10000));
  opt.runs.max_runs = static_cast<int>(bounded("max-runs", 200, 1, 100000));
  opt.runs.max_particles = bounded("max-particles", 200000, 1, 100000000);
  opt.runs.threads = static_cast<int>(bounded("threads", 0, 0, 1024));
  opt.runs.resume_interrupted = a.has("resume");
  // Who may use it: a token from --token or HOPPER_TOKEN; an address other people can reach
  // is not served without one.
  opt.token = a.get("token", "");
  if (opt.token.empty()) {
    if (const char* env = std::getenv("HOPPER_TOKEN")) opt.token = env;
  }
  if (a.has("token") && opt.token.empty()) throw hopper::UsageError("--token must not be empty");
  if (opt.token.empty() && !is_loopback(opt.host)) {
    throw hopper::UsageError("--host " + opt.host + " can be reached from other machines: give "
                             "the service a token (--token T, or the environment variable "
                             "HOPPER_TOKEN=T), which every /api/ request must then send as "
                             "\"Authorization: Bearer T\"");
  }
  // What a scene may cost (run/estimate.hpp): 0 turns a limit off.
  const auto number = [&](const char* flag, double def) {
    const std::string v = a.get(flag, "");
    if (v.empty()) return def;
    char* end = nullptr;
    const double x = std::strtod(v.c_str(), &end);
    if (end != v.c_str() + v.size() || !(x >= 0) || !(x < 1e18)) {
      throw hopper::UsageError(std::string("--") + flag + " must be a number in [0, 1e18), got " +
                               v);
    }
    return x;
  };
  const hopper::server::ManagerOptions defaults;
  opt.runs.max_work_seconds = number("max-work", defaults.max_work_seconds);
  opt.runs.max_output_bytes =
      static_cast<std::uint64_t>(number("max-output-bytes", double(defaults.max_output_bytes)));
  opt.runs.max_stop_latency = number("max-stop-latency", defaults.max_stop_latency);
  opt.runs.min_free_bytes =
      static_cast<std::uint64_t>(number("min-free-bytes", double(defaults.min_free_bytes)));
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  hopper::server::HttpServer server(opt);
  // --start PRESET: a first run of that preset, queued as POST /api/runs would; checked before
  // the server binds, so a bad preset ends here with nothing started.
  std::string started;
  if (const std::string preset = a.get("start", ""); !preset.empty()) {
    try {
      started = server.runs().create({{"preset", preset}});
    } catch (const hopper::server::ServiceError& e) {
      throw hopper::UsageError(std::string("--start ") + preset + ": " + e.what());
    }
  }
  const int port = server.start();
  std::cerr << "hopper serve: listening on " << opt.host << ":" << port << "; runs in "
            << opt.runs.data_dir << " (" << server.runs().list().size() << " found), presets from "
            << opt.runs.scenes_dir << "\n";
  if (!started.empty()) {
    std::cerr << "hopper serve: started run " << started << " of preset " << a.get("start", "")
              << "\n";
  }
  std::cerr << "open http://" << (opt.host == "0.0.0.0" ? std::string("127.0.0.1") : opt.host)
            << ":" << port << "/\n";
  while (!g_stop.load()) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  std::cerr << "hopper serve: stopping (runs are stopped and their files closed)\n";
  server.stop();
  std::cerr << "hopper serve: stopped\n";
  return 0;
}

int cmd_bench(const hopper::Args& a) {
  const std::string path = a.positional.empty()
                               ? std::string(HOPPER_SCENES_DIR) + "/hopper-paper.json"
                               : a.positional[0];
  const hopper::LoadedScene s = hopper::load_scene_file(path, a.sets);
  hopper::BenchOptions opt;
  opt.steps = a.get_int("steps", 2000);
  opt.threads = static_cast<int>(a.get_int("threads", 0));
  opt.repeat = static_cast<int>(a.get_int("repeat", 3));
  opt.effects_table = a.has("effects");
  opt.averaging = a.has("averaging");
  opt.settled = a.get("settled", "");
  opt.save_settled = a.get("save-settled", "");
  if (opt.steps < 1 || opt.repeat < 1) throw hopper::UsageError("--steps and --repeat must be >= 1");
  std::cout << hopper::run_bench(s, opt).dump() << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // OpenMP threads that wait at a barrier spin for a while before sleeping (libgomp: 300,000
  // spins). On a shared machine a long spin steals the core from the thread being waited for,
  // and a step has several barriers: 2 threads ran 10-30x slower than 1 under load. A short
  // spin keeps barriers cheap without that. libgomp reads its settings when it is loaded,
  // before main, so the process starts itself again with the setting; a user's own wins.
  if (std::getenv("GOMP_SPINCOUNT") == nullptr && std::getenv("OMP_WAIT_POLICY") == nullptr) {
    setenv("GOMP_SPINCOUNT", kSpinCount, 1);
    execv("/proc/self/exe", argv);  // returns only on failure: then carry on as we are
  }
  try {
    const hopper::Args a = hopper::parse_args(
        argc, argv,
        {"out", "threads", "steps", "repeat", "settled", "save-settled", "host", "port", "data",
         "web", "scenes", "start", "max-concurrent", "max-queued", "max-runs", "max-particles", "max-body",
         "http-threads", "vary", "reference", "r", "z", "token", "max-work", "max-output-bytes",
         "max-stop-latency", "min-free-bytes", "width", "height"},
        {"effects", "averaging", "help", "json", "resume"});
    if (a.command == "run") return cmd_run(a);
    if (a.command == "resume") return cmd_resume(a);
    if (a.command == "validate") return cmd_validate(a);
    if (a.command == "bench") return cmd_bench(a);
    if (a.command == "average") return cmd_average(a);
    if (a.command == "probe") return cmd_probe(a);
    if (a.command == "sweep") return cmd_sweep(a);
    if (a.command == "chart") return cmd_chart(a);
    if (a.command == "serve") return cmd_serve(a);
    if (a.command == "help" || a.command == "--help" || a.command == "-h" || a.has("help")) {
      std::cout << kUsage;
      return 0;
    }
    std::cerr << (a.command.empty() ? std::string("hopper: no command\n")
                                    : "hopper: unknown command '" + a.command + "'\n")
              << kUsage;
    return 2;
  } catch (const hopper::UsageError& e) {
    std::cerr << "hopper: " << e.what() << "\n" << kUsage;
    return 2;
  } catch (const hopper::Failure& e) {
    std::cerr << "hopper: " << (e.kind == hopper::FailureKind::InvalidInput ? "invalid scene: " : "")
              << e.what() << "\n";
    return hopper::exit_code(e.kind);
  } catch (const std::exception& e) {
    std::cerr << "hopper: " << e.what() << "\n";
    return 1;
  }
}
