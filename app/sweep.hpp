// `hopper sweep` (SPEC.md "Command line"; issue 11 "What accuracy costs"): a scene run once per
// combination of the values of some keys, to show what a cheaper setting loses and what it
// saves.
//
//   hopper sweep SCENE.json --vary KEY.PATH=V1,V2,... [--vary ...] [--reference KEY.PATH=V]...
//                [--out DIR] [--threads K] [--set KEY.PATH=VALUE]...
//
// Combinations: the cartesian product of the --vary lists, the first --vary varying slowest.
// Values are JSON as for --set (`time_step=0.001,0.0005`); the list is cut at commas outside
// brackets, braces and strings, so arrays and objects are values too
// (`--vary 'effects={},{"friction":false}'`). The pseudo-key `threads` varies the run's thread
// count (not a scene key). The reference row is the combination of the --reference values, by
// default the first value of each --vary.
//
// Runs: one simulation per combination of the keys that are not under `averaging`, each into
// DIR/runs/NNN/ with `run_scene`. Keys under `averaging` only change the averaging: their
// combinations share one simulation, whose averaging is then replayed over its stored
// snapshots (`average_run`) into DIR/runs/NNN/averaging/RRR/fields.h5, RRR the row. That
// simulation is run with its in-run averaging off (averaging.times = []), snapshots with
// contacts (when a field needs them) at an interval no coarser than the finest
// sample_interval asked; the overrides are printed and kept in sweep.json.
//
// Bad input is refused before anything runs or any directory is made (SceneError naming the
// key and the value; exit 2): an unknown key, a value that fails the scene's validation (every
// combination is parsed first), a key varied twice, an empty list or value, a value given
// twice, a --reference of a key not varied or of a value not in its list, an averaging key
// varied on a scene without averaging.times.
//
// Outputs: DIR/sweep.csv (columns below), DIR/pareto.png (errors against cost, render_pareto),
// DIR/sweep.json (the plan, the overrides, each row with its error message, the load
// averages), and the table on stdout. A combination that fails numerically is a row with state
// `failed` and empty metrics; the sweep goes on.
//
// Columns of sweep.csv, in this order (empty where a value does not exist):
//   <key path>            one per --vary, the value as given
//   wall_seconds          the row's wall time: its simulation's (the whole run: fill, settle,
//                         discharge, averaging and images as the scene asks), plus its replay's
//                         for an averaging row
//   particle_steps_per_s  of its simulation: the particles of each series.csv row times the steps
//                         to the next, summed, over its wall time (the whole run)
//   packing_fraction      of the settled bed when the orifice opened (status.json "packing")
//   bed_height            the same [d]
//   discharge_rate        least-squares slope of discharged against time over the rows of
//                         series.csv where 10-60 % of the initial particles have left
//                         (analysis/discharge.hpp) [particles / sqrt(d/g)]; empty when the run
//                         did not get past 60 %
//   corner_stress         T_zz at the bottom corner, r = R - 1.5, z = 1.5, from fields.h5
//                         (bilinear between grid points), the mean over its frames
//                         [pi rho_p d g / 6]; compressive stress is negative
//   restitution           (time_step or material.* varied) the rebound of a head-on impact of
//                         two spheres of the scene's smallest diameter at relative speed
//                         1 sqrt(g d), simulated with the row's material and time step
//                         (analysis/contact_checks.hpp)
//   contact_time          the same impact with c_n = 0, from touching to apart [sqrt(d/g)]
//   <q>_<probe>           (averaging keys varied) q = vz (u_z) or trT (T_rr + T_thth + T_zz) at
//                         the probe points of analysis/probe_points.hpp (axis12: r = 0,
//                         z = 12 d in the paper's hopper, scaled by D/20; orifice: r = 0,
//                         z = 2 D/20; wall12: r = R - 1.5, z = 12 D/20; corner: r = R - 1.5,
//                         z = 1.5), the mean over the frames
//   <metric>_error        for each metric above from packing_fraction on: the relative
//                         difference from the reference row, (v - v_ref) / |v_ref|; 0 on the
//                         reference row
//   restitution_vs_closed_form, contact_time_vs_closed_form
//                         relative difference of the simulated impact from the closed forms:
//                         e from c_n = -sqrt(5/6) beta, beta = ln e / sqrt(ln^2 e + pi^2), and
//                         Hertz's t_c = 2.868 (m*^2 / (R* E*^2 v))^(1/5)
//   energy_drift          relative change of the total energy of 27 elastic frictionless
//                         spheres in a closed box without gravity over 20 time units at the
//                         row's time step and material (exactly 0 for exact integration)
//   <q>_<probe>_bias, <q>_<probe>_noise
//                         the mean and the standard deviation over the frames of the row's
//                         value minus the reference row's at the same frame time, relative to
//                         the largest rms of q over the probe points in the reference (so a
//                         point where q is near 0 does not divide by 0)
//   field_error           the largest sqrt(bias^2 + noise^2) over the probes and quantities
//   simulation_seconds, averaging_seconds
//                         wall time of the row's simulation, and of its replay
//   frame_seconds         averaging wall time per frame: the replay's over its frames, or the
//                         in-run averaging thread's busy time over its frames
//   frames                frames in the row's fields.h5
//   beverloo_rate         Beverloo's W = C rho_b sqrt(g) (D0 - k d)^(5/2) / <m>, C = 0.58,
//                         k = 1.5, rho_b the measured bulk density, d the mean diameter
//                         [particles / sqrt(d/g)]
//   load_average          the 1-minute load average when the row ended
//   state                 finished, failed, stopped or not_run
//   run_dir, fields       the row's run directory and fields.h5, relative to DIR
//   error                 why the row failed
// Metrics marked "(... varied)" appear only in sweeps of those keys; a column no row has a
// value for is left out.
#pragma once

#include <atomic>
#include <cstddef>
#include <functional>
#include <string>
#include <vector>

namespace hopper {

// The text of `hopper sweep --help`.
extern const char* const kSweepHelp;

// One --vary: a key path and its values, each the text of a JSON value (or a bare string).
struct SweepAxis {
  std::string key;
  std::vector<std::string> values;
  // Under `averaging`: replayed over a shared simulation's snapshots, not simulated again.
  bool averaging() const;
  // The pseudo-key `threads`: the run's thread count, not a scene key.
  bool threads() const { return key == "threads"; }
};

struct SweepPlan {
  std::vector<SweepAxis> axes;
  std::vector<std::size_t> reference;  // per axis, the index of its reference value

  // Every combination, a value index per axis, the first axis varying slowest.
  std::vector<std::vector<std::size_t>> combinations() const;
  // The index of the reference combination in combinations().
  std::size_t reference_row() const;
  // "time_step=0.0005 material.youngs_modulus=5000"
  std::string label(const std::vector<std::size_t>& combination) const;
};

// "V1,V2,..." cut at the commas outside brackets, braces and double-quoted strings; each part
// trimmed of surrounding blanks.
std::vector<std::string> split_top_level(const std::string& list);

// The plan of --vary KEY=V1,V2,... and --reference KEY=V arguments. Throws SceneError naming
// the key (and the value) for: no '=' or an empty key, an empty list or value, a value given
// twice, a key varied twice, a --reference of a key that is not varied, or of a value not in its
// list (values compare as JSON: 5e-4 is 0.0005). Values of `threads` must be whole numbers >= 1.
// Scene keys and values are checked against the scene by run_sweep, before anything runs.
SweepPlan parse_sweep_plan(const std::vector<std::string>& varies,
                           const std::vector<std::string>& references);

struct SweepOptions {
  std::string scene_path;
  std::vector<std::string> sets;        // --set, applied to the scene before the varied values
  std::vector<std::string> varies;      // --vary
  std::vector<std::string> references;  // --reference
  std::string out_dir;                  // "" = sweeps/<scene name>
  int threads = 0;                      // 0 = all cores (the `threads` key overrides per row)
  const std::atomic<bool>* stop = nullptr;
  // Progress lines (stderr in `hopper sweep`); none when empty.
  std::function<void(const std::string&)> log;
  int image_width = 1024, image_height = 768;  // pareto.png
};

struct SweepResult {
  std::string out_dir, csv_path, png_path, json_path;
  std::vector<std::string> header;             // sweep.csv's columns
  std::vector<std::vector<std::string>> rows;  // its fields, as written
  std::string table;                           // the table `hopper sweep` prints
  std::size_t reference_row = 0;
  std::size_t simulations = 0;  // run directories made
  std::size_t failed = 0;       // rows not finished
  bool stopped = false;
};

// Validates every combination (throws SceneError before anything is written), then runs them
// and writes sweep.csv, sweep.json and pareto.png into out_dir. Also throws SceneError when
// out_dir exists, is not empty and is not an earlier sweep's (its sweep.json); an earlier
// sweep's runs/, sweep.csv, sweep.json and pareto.png are replaced.
SweepResult run_sweep(const SweepOptions& options);

}  // namespace hopper
