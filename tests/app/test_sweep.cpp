// `hopper sweep` (app/sweep.hpp) and the physics it reports (analysis/discharge.hpp,
// analysis/contact_checks.hpp): the combinations and the reference row, every bad input refused
// with exit 2 naming the key before a run directory exists, sweep.csv's header and the reference
// row's zero errors, an averaging-only sweep replayed over one simulation with field errors, the
// discharge fit against a synthetic series of known slope, and the impact metric against the
// closed forms. Scenes of a few hundred spheres and short stages, one thread.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "analysis/contact_checks.hpp"
#include "analysis/discharge.hpp"
#include "app/sweep.hpp"
#include "io/fields_h5.hpp"
#include "io/run_files.hpp"
#include "io/scene_json.hpp"
#include "render/image.hpp"
#include "tests/support/process.hpp"
#include "tests/support/temp_dir.hpp"
#include "tests/support/text_file.hpp"

namespace hopper {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// 400 spheres in a hopper of diameter 8 with an orifice of 4: settled in a few time units,
// 60 % discharged after about 28 (Beverloo: 10 per time unit); fields on a coarse grid.
json tiny_hopper() {
  return json::parse(R"({
    "name": "tiny",
    "seed": 3,
    "hopper": {"diameter": 8, "orifice_diameter": 4, "height": 30},
    "particles": {"fill": {"count": 400, "diameter_min": 0.8, "diameter_max": 1.0,
                           "initial_speed": 0.3}},
    "stages": [
      {"name": "fill", "duration": 1},
      {"name": "settle", "until": {"kinetic_energy_below": 1e-3}, "max_duration": 6},
      {"name": "discharge", "open_orifice": true, "duration": 40}
    ],
    "output": {"snapshot_interval": 0, "contacts": false, "series_interval": 0.1},
    "averaging": {"spatial_width": 1.5, "temporal_width": 1, "sample_interval": 0.5,
                  "grid": {"spacing": 1}, "azimuthal_samples": 4, "times": [2, 4, 6, 8],
                  "fields": ["density", "velocity", "stress"]}
  })");
}

fs::path write_scene(const fs::path& dir, const json& j) {
  const fs::path p = dir / "scene.json";
  std::ofstream(p) << j.dump(2);
  return p;
}

std::size_t index_of(const std::vector<std::string>& header, const std::string& name) {
  for (std::size_t k = 0; k < header.size(); ++k)
    if (header[k] == name) return k;
  ADD_FAILURE() << "no column " << name;
  return 0;
}

// ---- The plan ----------------------------------------------------------------------------------

TEST(SweepPlan, CombinationsAreTheCartesianProductWithTheFirstKeySlowest) {
  const SweepPlan plan =
      parse_sweep_plan({"time_step=0.001,0.0005", "material.friction=0.3, 0.6 ,0.9"}, {});
  ASSERT_EQ(plan.axes.size(), 2u);
  EXPECT_EQ(plan.axes[1].values, (std::vector<std::string>{"0.3", "0.6", "0.9"}));
  const auto c = plan.combinations();
  ASSERT_EQ(c.size(), 6u);
  EXPECT_EQ(c[0], (std::vector<std::size_t>{0, 0}));
  EXPECT_EQ(c[1], (std::vector<std::size_t>{0, 1}));
  EXPECT_EQ(c[3], (std::vector<std::size_t>{1, 0}));
  EXPECT_EQ(c[5], (std::vector<std::size_t>{1, 2}));
  // Default reference: the first value of each.
  EXPECT_EQ(plan.reference_row(), 0u);
  EXPECT_EQ(plan.label(c[4]), "time_step=0.0005 material.friction=0.6");
}

TEST(SweepPlan, ReferenceRowIsTheGivenValuesComparedAsJson) {
  const SweepPlan plan =
      parse_sweep_plan({"time_step=0.001,0.0005", "material.friction=0.3,0.6,0.9"},
                       {"time_step=5e-4", "material.friction=0.60"});
  EXPECT_EQ(plan.reference, (std::vector<std::size_t>{1, 1}));
  EXPECT_EQ(plan.reference_row(), 4u);
  EXPECT_EQ(plan.combinations()[plan.reference_row()], (std::vector<std::size_t>{1, 1}));
}

TEST(SweepPlan, ValuesAreCutAtTopLevelCommasOnly) {
  EXPECT_EQ(split_top_level("[0,0,-1],[0,0,-0.5]"),
            (std::vector<std::string>{"[0,0,-1]", "[0,0,-0.5]"}));
  EXPECT_EQ(split_top_level(R"({},{"friction":false,"x":[1,2]})"),
            (std::vector<std::string>{"{}", R"({"friction":false,"x":[1,2]})"}));
  EXPECT_EQ(split_top_level(R"("a,b",c)"), (std::vector<std::string>{"\"a,b\"", "c"}));
  const SweepPlan plan = parse_sweep_plan({R"(effects={},{"rolling_friction":false})"}, {});
  ASSERT_EQ(plan.axes[0].values.size(), 2u);
  EXPECT_TRUE(parse_sweep_plan({"averaging.spatial_width=2,4"}, {}).axes[0].averaging());
  EXPECT_FALSE(parse_sweep_plan({"averaging_x=2,4"}, {}).axes[0].averaging());
}

TEST(SweepPlan, BadPlansNameTheKey) {
  const auto refused = [](std::vector<std::string> v, std::vector<std::string> r,
                          const std::string& key, const std::string& also) {
    try {
      parse_sweep_plan(v, r);
      ADD_FAILURE() << "accepted " << v[0];
    } catch (const SceneError& e) {
      EXPECT_EQ(e.key_path, key) << e.what();
      EXPECT_NE(std::string(e.what()).find(also), std::string::npos) << e.what();
    }
  };
  refused({"time_step=0.001", "time_step=0.002"}, {}, "time_step", "twice");
  refused({"time_step="}, {}, "time_step", "empty");
  refused({"time_step=0.001,,0.002"}, {}, "time_step", "empty value");
  refused({"time_step=0.001,1e-3"}, {}, "time_step", "twice");
  refused({"time_step=0.001"}, {"material.friction=0.5"}, "material.friction", "not varied");
  refused({"time_step=0.001,0.002"}, {"time_step=0.003"}, "time_step", "0.003");
  refused({"threads=1,0"}, {}, "threads", "0");
}

// ---- Bad input through the binary: exit 2, the key named, nothing made ----------------------

TEST(SweepCommand, BadInputExitsTwoNamingTheKeyBeforeAnyRunDirectory) {
  const test::TempDir temp("hopper_sweep_bad", test::TempDir::IfTestFailed);
  const fs::path scene = write_scene(temp.path(), tiny_hopper());
  struct Case {
    std::vector<std::string> args;
    std::vector<std::string> named;  // in stderr
  };
  const std::vector<Case> cases = {
      {{"--vary", "material.youngs_modulu=1000,2000"}, {"material.youngs_modulu", "unknown key"}},
      {{"--vary", "time_step=0.001,-1"}, {"time_step", "-1"}},
      // Valid alone, refused in the scene: an orifice wider than the hopper.
      {{"--vary", "hopper.orifice_diameter=4,9"}, {"hopper.orifice_diameter", "9"}},
      {{"--vary", "time_step=0.001", "--vary", "time_step=0.002"}, {"time_step", "twice"}},
      {{"--vary", "time_step="}, {"time_step", "empty"}},
      {{"--vary", "material.friction=0.5,,0.6"}, {"material.friction", "empty value"}},
      {{"--vary", "time_step=0.001,0.002", "--reference", "material.friction=0.5"},
       {"material.friction", "not varied"}},
      {{"--vary", "time_step=0.001,0.002", "--reference", "time_step=0.003"},
       {"time_step", "0.003"}},
      // An averaging key on a scene that asks for no frames.
      {{"--vary", "averaging.spatial_width=1,2", "--set", "averaging.times=[]"},
       {"averaging.times", "empty"}},
  };
  int k = 0;
  for (const Case& c : cases) {
    const fs::path out = temp.path() / ("out" + std::to_string(k++));
    std::vector<std::string> args = {"sweep",      scene.string(), "--out",
                                     out.string(), "--threads",    "1"};
    args.insert(args.end(), c.args.begin(), c.args.end());
    const test::Process p = test::run_hopper(args, temp.path());
    SCOPED_TRACE(c.args[1]);
    EXPECT_EQ(p.exit_code, 2) << p.err;
    for (const std::string& s : c.named) EXPECT_NE(p.err.find(s), std::string::npos) << p.err;
    EXPECT_FALSE(fs::exists(out)) << "a directory was made before the input was refused";
  }
}

// ---- A time-step sweep: header, zero errors on the reference row ----------------------------

TEST(SweepRun, CsvHeaderAndTheReferenceRowsZeroErrors) {
  const test::TempDir temp("hopper_sweep_csv", test::TempDir::IfTestFailed);
  SweepOptions o;
  o.scene_path = write_scene(temp.path(), tiny_hopper()).string();
  o.varies = {"time_step=0.001,0.0015"};
  o.references = {"time_step=0.0015"};
  o.out_dir = (temp.path() / "sweep").string();
  o.threads = 1;
  o.image_width = 400;
  o.image_height = 300;
  const SweepResult r = run_sweep(o);
  ASSERT_EQ(r.rows.size(), 2u);
  EXPECT_EQ(r.reference_row, 1u);
  EXPECT_EQ(r.simulations, 2u);
  EXPECT_EQ(r.failed, 0u);
  // The columns SPEC.md fixes, in order, then the errors of each metric.
  const std::vector<std::string> spec = {"time_step",        "wall_seconds", "particle_steps_per_s",
                                         "packing_fraction", "bed_height",   "discharge_rate"};
  ASSERT_GE(r.header.size(), spec.size());
  EXPECT_EQ(std::vector<std::string>(r.header.begin(), r.header.begin() + 6), spec);
  for (const char* c : {"packing_fraction_error", "bed_height_error", "discharge_rate_error",
                        "corner_stress", "corner_stress_error", "restitution_error",
                        "contact_time_error", "restitution_vs_closed_form",
                        "contact_time_vs_closed_form", "energy_drift", "beverloo_rate", "state"}) {
    index_of(r.header, c);
  }
  // The file says the same.
  const std::vector<std::string> lines = test::lines_of(test::slurp(r.csv_path));
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(test::split(lines[0], ','), r.header);
  const auto& ref = r.rows[1];
  const auto& other = r.rows[0];
  for (std::size_t k = 0; k < r.header.size(); ++k) {
    const std::string& name = r.header[k];
    if (name.size() > 6 && name.compare(name.size() - 6, 6, "_error") == 0) {
      EXPECT_EQ(ref[k], "0") << name << " on the reference row";
    }
  }
  // The other row's error is its relative difference (to the 9 digits written).
  for (const char* m : {"packing_fraction", "discharge_rate", "corner_stress", "restitution"}) {
    const double v = std::stod(other[index_of(r.header, m)]);
    const double v_ref = std::stod(ref[index_of(r.header, m)]);
    const double e = std::stod(other[index_of(r.header, std::string(m) + "_error")]);
    EXPECT_NEAR(e, (v - v_ref) / std::abs(v_ref), 1e-7) << m;
  }
  // The discharge got through 10-60 %: a rate near Beverloo's (within 30 %), both rows.
  for (const auto& row : r.rows) {
    EXPECT_EQ(row[index_of(r.header, "state")], "finished");
    const double rate = std::stod(row[index_of(r.header, "discharge_rate")]);
    const double w = std::stod(row[index_of(r.header, "beverloo_rate")]);
    EXPECT_NEAR(rate / w, 1.0, 0.3);
  }
  // The throughput counts the particles as they leave: between the particles at the end and
  // at the start, times the steps, per wall second.
  for (std::size_t k = 0; k < 2; ++k) {
    const RunStatus st =
        read_status((temp.path() / "sweep" / "runs" / ("00" + std::to_string(k))).string());
    const double done = std::stod(r.rows[k][index_of(r.header, "particle_steps_per_s")]) *
                        std::stod(r.rows[k][index_of(r.header, "wall_seconds")]);
    EXPECT_GT(done, 0.99 * static_cast<double>(st.step * st.particles));
    EXPECT_LT(done, 1.01 * static_cast<double>(st.step * 400));
  }
  EXPECT_TRUE(fs::is_directory(temp.path() / "sweep" / "runs" / "000"));
  EXPECT_TRUE(fs::is_directory(temp.path() / "sweep" / "runs" / "001"));
  const Image png = read_png(r.png_path);
  EXPECT_EQ(png.width, 400);
  EXPECT_EQ(png.height, 300);
  EXPECT_TRUE(fs::exists(r.json_path));
  EXPECT_NE(r.table.find("0.0015"), std::string::npos);
}

// ---- An averaging-only sweep: one simulation, the averaging replayed per row -----------------

TEST(SweepRun, AveragingOnlyVaryReplaysOneSimulationAndGivesFieldErrors) {
  const test::TempDir temp("hopper_sweep_avg", test::TempDir::IfTestFailed);
  json scene = tiny_hopper();
  scene["stages"][2]["duration"] = 10;  // the frames end at 8.5
  SweepOptions o;
  o.scene_path = write_scene(temp.path(), scene).string();
  o.varies = {"averaging.spatial_width=1.5,3", "averaging.sample_interval=0.25,0.5"};
  o.out_dir = (temp.path() / "sweep").string();
  o.threads = 1;
  o.image_width = 400;
  o.image_height = 300;
  const SweepResult r = run_sweep(o);
  ASSERT_EQ(r.rows.size(), 4u);
  EXPECT_EQ(r.simulations, 1u);
  // One simulation run directory, and a fields.h5 per row under it.
  const fs::path runs = temp.path() / "sweep" / "runs";
  std::size_t run_dirs = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(runs)) ++run_dirs;
  EXPECT_EQ(run_dirs, 1u);
  EXPECT_FALSE(fs::exists(runs / "000" / "fields.h5")) << "the simulation itself averaged";
  for (const char* row : {"000", "001", "002", "003"}) {
    const fs::path f = runs / "000" / "averaging" / row / "fields.h5";
    ASSERT_TRUE(fs::exists(f)) << f;
    EXPECT_EQ(list_field_frames(f.string()).size(), 4u) << f;
  }
  // The simulation stored what the replays need, and averaged nothing itself.
  const json run_scene = read_json_file((runs / "000" / "scene.json").string());
  EXPECT_DOUBLE_EQ(run_scene["output"]["snapshot_interval"].get<double>(), 0.25);
  EXPECT_TRUE(run_scene["output"]["contacts"].get<bool>());
  EXPECT_TRUE(run_scene["averaging"]["times"].empty());
  // The simulation's metrics are shared; the field errors are 0 on the reference row only.
  const std::size_t fe = index_of(r.header, "field_error");
  const std::size_t pf = index_of(r.header, "packing_fraction");
  index_of(r.header, "vz_axis12_bias");
  index_of(r.header, "trT_corner_noise");
  index_of(r.header, "frame_seconds");
  for (const auto& row : r.rows) EXPECT_EQ(row[pf], r.rows[0][pf]);
  EXPECT_EQ(r.rows[0][fe], "0");
  const double wide = std::stod(r.rows[2][fe]);    // spatial_width 3, sample_interval 0.25
  const double coarse = std::stod(r.rows[1][fe]);  // spatial_width 1.5, sample_interval 0.5
  EXPECT_GT(wide, 0.0);
  EXPECT_GT(coarse, 0.0);
  // Doubling the kernel's width moves the fields far more than halving the samples in time.
  EXPECT_GT(wide, 3 * coarse);
}

// ---- The physics the sweep reports -----------------------------------------------------------

TEST(DischargeFit, RecoversTheSlopeOfASyntheticSeriesOverTenToSixtyPercent) {
  // 1000 particles; none leave before t = 5, then 12 per time unit with a ripple of +-0.4,
  // and from 70 % on only 3 per time unit (the fit must not see that part).
  std::vector<DischargePoint> rows;
  for (int k = 0; k <= 1500; ++k) {
    const double t = 0.1 * k;
    double n = t < 5 ? 0 : 12 * (t - 5) + 0.4 * std::sin(7 * t);
    if (n > 700) n = 700 + 3 * (t - 5 - 700.0 / 12);
    rows.push_back({t, std::max(0.0, std::floor(n))});
  }
  const DischargeFit fit = fit_discharge_rate(rows, 1000);
  ASSERT_TRUE(fit.reached);
  EXPECT_NEAR(fit.rate, 12.0, 0.01 * 12.0);
  EXPECT_NEAR(fit.t_begin, 5 + 100.0 / 12, 0.15);
  EXPECT_NEAR(fit.t_end, 5 + 600.0 / 12, 0.15);
  // A series that stops at 50 % has no rate.
  std::vector<DischargePoint> half;
  for (const DischargePoint& p : rows)
    if (p.discharged <= 500) half.push_back(p);
  const DischargeFit none = fit_discharge_rate(half, 1000);
  EXPECT_FALSE(none.reached);
  EXPECT_TRUE(std::isnan(none.rate));
  // Beverloo for the paper's orifice: D0 = 8, d uniform in 0.8-1.0, rho_b = 1.15: 90-100 per
  // time unit (PHYSICS.md).
  const double w = beverloo_rate(1.15, 8, uniform_size_moments(0.8, 1.0, 6 / M_PI));
  EXPECT_GT(w, 85);
  EXPECT_LT(w, 105);
}

TEST(ImpactCheck, ClosedFormsAreThoseOfPhysicsMd) {
  // Two d = 1 spheres of the paper's material: t_c = 0.04809 at v = 1, 0.07622 at v = 0.1.
  const MaterialDef m;
  const double e_star = effective_modulus(m);
  EXPECT_NEAR(hertz_contact_time(e_star, 0.25, 0.5, 1.0), 0.04809, 1e-5);
  EXPECT_NEAR(hertz_contact_time(e_star, 0.25, 0.5, 0.1), 0.07622, 1e-5);
  EXPECT_NEAR(restitution_of_damping(0.3), 0.3352, 1e-4);
  EXPECT_EQ(restitution_of_damping(0.0), 1.0);
  EXPECT_TRUE(std::isnan(restitution_of_damping(0.95)));
}

TEST(ImpactCheck, SimulatedImpactMeetsTheClosedFormsAtASmallTimeStep) {
  const MaterialDef m;  // E = 50000, nu = 0.3, c_n = 0.3
  const ImpactCheck fine = head_on_impact(m, true, 1e-5, 1.0, 1.0);
  ASSERT_TRUE(fine.ok) << fine.error;
  EXPECT_NEAR(fine.contact_time_closed_form, 0.04809, 1e-5);
  // 2.868 has four digits: 0.2 %.
  EXPECT_NEAR(fine.contact_time, 0.04809, 0.002 * 0.04809);
  EXPECT_NEAR(fine.restitution, 0.3352, 0.002 * 0.3352);
  // Without damping the rebound is elastic.
  const ImpactCheck elastic = head_on_impact(m, false, 1e-5, 1.0, 1.0);
  ASSERT_TRUE(elastic.ok);
  EXPECT_NEAR(elastic.restitution, 1.0, 1e-6);
  // A coarse step misses by more (at dt = t_c / 10 still within 5 %).
  const ImpactCheck coarse = head_on_impact(m, true, 0.0048, 1.0, 1.0);
  ASSERT_TRUE(coarse.ok) << coarse.error;
  const double dev_fine = std::abs(fine.restitution / fine.restitution_closed_form - 1);
  const double dev_coarse = std::abs(coarse.restitution / coarse.restitution_closed_form - 1);
  EXPECT_GT(dev_coarse, dev_fine);
  EXPECT_LT(dev_coarse, 0.05);
  EXPECT_NEAR(coarse.contact_time, 0.04809, 0.05 * 0.04809);
}

TEST(EnergyDrift, ElasticBoxConservesEnergyBetterAtSmallerSteps) {
  const MaterialDef m;
  const EnergyDriftCheck fine = elastic_box_energy_drift(m, 1e-4, 5.0);
  const EnergyDriftCheck coarse = elastic_box_energy_drift(m, 2e-3, 5.0);
  ASSERT_TRUE(fine.ok) << fine.error;
  ASSERT_TRUE(coarse.ok) << coarse.error;
  EXPECT_GT(fine.initial, 0);
  EXPECT_LT(std::abs(fine.drift), 1e-4);
  EXPECT_GT(coarse.max_deviation, fine.max_deviation);
}

}  // namespace
}  // namespace hopper
