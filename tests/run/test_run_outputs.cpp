// `hopper run` and its run directory, through the binary (SPEC.md "Command line" and "A run
// directory"): the files and their layout, survival of SIGKILL, output that never changes the
// simulation, exit codes and messages for invalid scenes, `hopper validate`, and progress lines.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include "io/run_files.hpp"
#include "io/scene_json.hpp"
#include "io/snapshot_h5.hpp"
#include "tests/support/process.hpp"
#include "tests/support/series_csv.hpp"
#include "tests/support/temp_dir.hpp"
#include "tests/support/text_file.hpp"

namespace hopper {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using test::column;
using test::lines_of;
using test::Process;
using test::read_series_csv;
using test::run_hopper;
using test::SeriesCsv;
using test::slurp;
using test::spawn_hopper;
using test::split;
using test::TempDir;
using test::wait_for;

constexpr const char* kSpecHeader =
    "time,stage,particles,discharged,kinetic_energy,wall_force_x,wall_force_y,wall_force_z";

class RunOutputs : public ::testing::Test {
 protected:
  fs::path write_scene(const std::string& name, const json& j) {
    const fs::path p = dir_ / (name + ".json");
    std::ofstream(p) << j.dump(2);
    return p;
  }
  // Runs a scene file into dir_/NAME with one simulation thread; stdout and stderr in dir_.
  Process run(const fs::path& scene, const std::string& out_name,
              std::vector<std::string> extra = {}) {
    std::vector<std::string> args = {
        "run", scene.string(), "--out", (dir_ / out_name).string(), "--threads", "1"};
    args.insert(args.end(), extra.begin(), extra.end());
    return run_hopper(args, dir_);
  }
  const TempDir temp_{"hopper_run_outputs", TempDir::IfTestFailed};
  const fs::path dir_ = temp_.path();
};

// 60 spheres in a hopper of diameter 6: 0.5 time units with the orifice closed, 0.5 open.
json tiny_scene() {
  return json::parse(R"({
    "name": "tiny",
    "seed": 3,
    "hopper": {"diameter": 6, "orifice_diameter": 2.5, "height": 20},
    "particles": {"fill": {"count": 60, "initial_speed": 0.5}},
    "stages": [{"name": "fill", "duration": 0.5},
               {"name": "discharge", "open_orifice": true, "duration": 0.5}],
    "output": {"snapshot_interval": 0.2, "contacts": true, "series_interval": 0.1}
  })");
}

// The largest gap between consecutive `time` values of series.csv, and the first and last.
struct Times {
  double first = NAN, last = NAN, largest_gap = 0;
};
Times series_times(const SeriesCsv& c) {
  Times t;
  const std::size_t k = column(c, "time");
  for (std::size_t r = 0; r < c.rows.size(); ++r) {
    const double x = std::stod(c.rows[r].at(k));
    if (r == 0) t.first = x;
    if (r > 0) t.largest_gap = std::max(t.largest_gap, x - t.last);
    t.last = x;
  }
  return t;
}

TEST_F(RunOutputs, TinyRunWritesEveryFileOfTheRunDirectory) {
  const json scene = tiny_scene();
  const Process p = run(write_scene("tiny", scene), "run");
  ASSERT_EQ(p.exit_code, 0) << p.err;
  const fs::path run_dir = dir_ / "run";

  // scene.json: the resolved scene, defaults filled in, and parsing it again gives the same.
  const json resolved = read_json_file((run_dir / "scene.json").string());
  EXPECT_EQ(resolved.at("name"), "tiny");
  EXPECT_EQ(resolved.at("time_step"), 0.001);
  EXPECT_EQ(resolved.at("material").at("youngs_modulus"), 50000);
  EXPECT_TRUE(resolved.at("effects").is_object());
  EXPECT_EQ(parse_scene(resolved, run_dir.string()).resolved, resolved);

  // status.json: finished, progress 1.
  const RunStatus st = read_status(run_dir.string());
  EXPECT_EQ(st.state, RunState::Finished);
  EXPECT_EQ(st.progress, 1.0);
  EXPECT_EQ(st.step, 1000);
  EXPECT_NEAR(st.time, 1.0, 1e-9);
  EXPECT_TRUE(st.error.empty());

  // series.csv: the header SPEC.md fixes, complete rows, one at least every snapshot interval.
  const std::string series = slurp(run_dir / "series.csv");
  ASSERT_EQ(series.rfind(kSpecHeader, 0), 0u) << series.substr(0, 200);
  const SeriesCsv csv = read_series_csv(run_dir / "series.csv");
  ASSERT_GE(csv.rows.size(), 6u);
  for (const auto& row : csv.rows) EXPECT_EQ(row.size(), csv.header.size());
  const Times t = series_times(csv);
  const double snapshot_interval = scene["output"]["snapshot_interval"];
  EXPECT_EQ(t.first, 0.0);
  EXPECT_NEAR(t.last, 1.0, 1e-9);
  EXPECT_LE(t.largest_gap, snapshot_interval + 1e-9);

  // snapshots.h5: /snapshots/000000 .. in order, at t = 0, 0.2, ..., 1.0, with discharge times
  // counted from the opening at t = 0.5 (before it: from the start). Tolerance 1e-9: the sum of
  // 1000 time steps.
  const std::string h5 = (run_dir / "snapshots.h5").string();
  const std::vector<SnapshotInfo> infos = list_snapshots(h5);
  ASSERT_EQ(infos.size(), 6u);
  for (std::size_t k = 0; k < infos.size(); ++k) {
    char key[32];
    std::snprintf(key, sizeof key, "%06d", static_cast<int>(k));
    EXPECT_EQ(infos[k].key, key);
    const double time = 0.2 * static_cast<double>(k);
    EXPECT_NEAR(infos[k].time, time, 1e-9) << key;
    EXPECT_NEAR(infos[k].discharge_time, time <= 0.5 ? time : time - 0.5, 1e-9) << key;
    const Snapshot s = read_snapshot(h5, infos[k].key);
    EXPECT_EQ(s.time, infos[k].time);
    EXPECT_EQ(s.discharge_time, infos[k].discharge_time);
    ASSERT_FALSE(s.id.empty());
    EXPECT_EQ(s.radius.size(), s.id.size());
    EXPECT_EQ(s.position.size(), s.id.size());
    EXPECT_EQ(s.velocity.size(), s.id.size());
    EXPECT_EQ(s.angular_velocity.size(), s.id.size());
    EXPECT_TRUE(s.has_contacts) << "output.contacts is on";
    if (k == 0) {
      EXPECT_EQ(s.id.size(), 60u);
    }
  }
}

TEST_F(RunOutputs, SeriesHasARowAtLeastEverySnapshotIntervalWhenSnapshotsAreDenser) {
  // SPEC.md: series.csv has "a row at least every snapshot interval", whatever series_interval.
  json scene = tiny_scene();
  scene["output"]["snapshot_interval"] = 0.05;
  scene["output"]["series_interval"] = 0.1;
  const Process p = run(write_scene("dense", scene), "run");
  ASSERT_EQ(p.exit_code, 0) << p.err;
  const Times t = series_times(read_series_csv(dir_ / "run" / "series.csv"));
  EXPECT_LE(t.largest_gap, 0.05 + 1e-9);
}

TEST_F(RunOutputs, EverySnapshotAndSeriesLineSurvivesSigkill) {
  // 1500 spheres settling: measured ~9,000 steps per wall second on one thread at first, so
  // that a snapshot every 2 time units is one every ~0.2 s of wall time, and 100 time units
  // last well over 10 s. The test kills it after three snapshots.
  const json scene = json::parse(R"({
    "name": "killed",
    "hopper": {"diameter": 10, "orifice_diameter": 4, "height": 40},
    "particles": {"fill": {"count": 1500, "initial_speed": 0.5}},
    "stages": [{"name": "fill", "duration": 100}],
    "output": {"snapshot_interval": 2, "contacts": true, "series_interval": 0.1}
  })");
  const fs::path run_dir = dir_ / "run";
  const pid_t pid = spawn_hopper(
      {"run", write_scene("killed", scene).string(), "--out", run_dir.string(), "--threads", "1"},
      dir_);
  ASSERT_GT(pid, 0);
  const std::string h5 = (run_dir / "snapshots.h5").string();
  // Poll until three snapshots are listed. The writer may hold the file (or be half-way
  // through an append) at any moment: a failed read is retried.
  std::size_t listed = 0;
  std::string last_error;
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60)) {
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) {
      FAIL() << "hopper exited before it could be killed:\n" << slurp(dir_ / "stderr.txt");
    }
    if (fs::exists(h5)) {
      try {
        listed = list_snapshots(h5).size();
      } catch (const std::exception& e) {
        last_error = e.what();
      }
    }
    if (listed >= 3) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_EQ(::kill(pid, SIGKILL), 0);
  const Process killed = wait_for(pid, dir_);
  ASSERT_GE(listed, 3u) << "never saw 3 snapshots; last read error: " << last_error;
  EXPECT_EQ(killed.signal, SIGKILL);

  // Every snapshot listed reads back completely.
  const std::vector<SnapshotInfo> infos = list_snapshots(h5);
  ASSERT_GE(infos.size(), listed);
  for (const SnapshotInfo& info : infos) {
    const Snapshot s = read_snapshot(h5, info.key);
    EXPECT_EQ(s.id.size(), 1500u) << info.key;
    EXPECT_EQ(s.radius.size(), 1500u) << info.key;
    EXPECT_EQ(s.position.size(), 1500u) << info.key;
    EXPECT_EQ(s.velocity.size(), 1500u) << info.key;
    EXPECT_EQ(s.angular_velocity.size(), 1500u) << info.key;
    EXPECT_TRUE(s.has_contacts) << info.key;
  }

  // series.csv holds only complete lines, each with the header's number of fields.
  bool complete = false;
  const std::vector<std::string> lines = lines_of(slurp(run_dir / "series.csv"), &complete);
  ASSERT_GE(lines.size(), 2u);
  EXPECT_TRUE(complete) << "the last line of series.csv is cut short";
  const std::size_t fields = split(lines[0], ',').size();
  for (std::size_t k = 1; k < lines.size(); ++k) {
    EXPECT_EQ(split(lines[k], ',').size(), fields) << "line " << k + 1 << ": " << lines[k];
  }
  // status.json is replaced atomically: it still reads, as a run that was running.
  const RunStatus st = read_status(run_dir.string());
  EXPECT_EQ(st.state, RunState::Running);
}

TEST_F(RunOutputs, WritingOutputDoesNotChangeTheSimulation) {
  json scene = tiny_scene();
  scene["particles"]["fill"]["count"] = 150;
  scene["stages"][0]["duration"] = 1.0;
  scene["stages"][1]["duration"] = 1.0;
  scene["output"]["series_interval"] = 0.05;
  json quiet = scene, busy = scene;
  quiet["output"]["snapshot_interval"] = 0;
  quiet["output"]["contacts"] = false;
  busy["output"]["snapshot_interval"] = 0.1;
  busy["output"]["contacts"] = true;
  ASSERT_EQ(run(write_scene("quiet", quiet), "quiet").exit_code, 0);
  ASSERT_EQ(run(write_scene("busy", busy), "busy").exit_code, 0);
  EXPECT_FALSE(fs::exists(dir_ / "quiet" / "snapshots.h5")) << "snapshot_interval 0: none";
  EXPECT_GE(list_snapshots((dir_ / "busy" / "snapshots.h5").string()).size(), 20u);

  const SeriesCsv a = read_series_csv(dir_ / "quiet" / "series.csv");
  const SeriesCsv b = read_series_csv(dir_ / "busy" / "series.csv");
  ASSERT_EQ(a.rows.size(), b.rows.size());
  ASSERT_GE(a.rows.size(), 40u);
  std::vector<std::pair<std::size_t, std::size_t>> common;
  for (std::size_t i = 0; i < a.header.size(); ++i)
    for (std::size_t j = 0; j < b.header.size(); ++j)
      if (a.header[i] == b.header[j]) common.emplace_back(i, j);
  ASSERT_GE(common.size(), 8u);
  for (std::size_t r = 0; r < a.rows.size(); ++r) {
    for (const auto& [i, j] : common) {
      ASSERT_EQ(a.rows[r].at(i), b.rows[r].at(j)) << "row " << r + 1 << ", column " << a.header[i];
    }
  }
}

TEST_F(RunOutputs, InvalidScenesExitWithCode2NamingTheKey) {
  struct Case {
    const char* what;
    json scene;
    const char* key;
  };
  json unknown_top = tiny_scene();
  unknown_top["time_stepp"] = 0.001;
  json unknown_nested = tiny_scene();
  unknown_nested["material"] = {{"fricton", 0.5}};
  json negative = tiny_scene();
  negative["time_step"] = -0.001;
  const std::vector<Case> cases = {{"unknown key", unknown_top, "time_stepp"},
                                   {"unknown nested key", unknown_nested, "material.fricton"},
                                   {"negative time_step", negative, "time_step"}};
  int n = 0;
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    const std::string out = "bad" + std::to_string(n++);
    const Process p = run(write_scene(out, c.scene), out);
    EXPECT_EQ(p.exit_code, 2) << p.err;
    EXPECT_NE(p.err.find(c.key), std::string::npos) << p.err;
    EXPECT_FALSE(fs::exists(dir_ / out / "status.json")) << "nothing runs for an invalid scene";
  }
}

TEST_F(RunOutputs, ValidatePrintsTheResolvedSceneWithEffectsAndContactLoops) {
  const Process p = run_hopper({"validate", write_scene("tiny", tiny_scene()).string()}, dir_);
  ASSERT_EQ(p.exit_code, 0) << p.err;
  const json j = json::parse(p.out);
  ASSERT_TRUE(j.contains("effects")) << p.out;
  ASSERT_TRUE(j.contains("contact_loops")) << p.out;
  EXPECT_TRUE(j["effects"].is_object());
  EXPECT_TRUE(j["contact_loops"].is_object());
  EXPECT_EQ(j["name"], "tiny");
}

TEST_F(RunOutputs, ProgressLinesOnStderrWhenNotATerminal) {
  const Process p = run(write_scene("tiny", tiny_scene()), "run");
  ASSERT_EQ(p.exit_code, 0) << p.err;
  const std::regex progress(R"(progress\s+(\d{1,3})%)");
  int lines = 0, last = -1;
  for (const std::string& line : lines_of(p.err)) {
    std::smatch m;
    if (!std::regex_search(line, m, progress)) continue;
    ++lines;
    last = std::stoi(m[1].str());
    EXPECT_EQ(line.find('\r'), std::string::npos) << "a terminal's redraw in a log: " << line;
  }
  EXPECT_GE(lines, 1) << p.err;
  EXPECT_EQ(last, 100) << p.err;
}

}  // namespace
}  // namespace hopper
