// status.json, series.csv and atomic JSON files of a run directory.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "io/run_files.hpp"
#include "tests/support/temp_dir.hpp"
#include "tests/support/text_file.hpp"

namespace hopper {
namespace {

namespace fs = std::filesystem;
using test::slurp;
using test::split;

class RunFiles : public ::testing::Test {
 protected:
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  const test::TempDir temp_{"hopper_run_files"};
  const fs::path dir_ = temp_.path();
};

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "(no exception)";
}

RunStatus sample_status() {
  RunStatus s;
  s.state = RunState::Running;
  s.stage = "discharge";
  s.stage_index = 2;
  s.time = 12.345678901234567;
  s.discharge_time = 1.0 / 3.0;
  s.step = 1234567890123LL;
  s.progress = 0.4375;
  s.particles = 24000;
  s.discharged = 1234;
  s.wall_seconds = 3600.5;
  s.particle_steps_per_s = 1.25e7;
  s.extra = {{"note", "hello"}, {"frames", {1, 2, 3}}};
  return s;
}

void expect_same(const RunStatus& a, const RunStatus& b) {
  EXPECT_EQ(a.state, b.state);
  EXPECT_EQ(a.stage, b.stage);
  EXPECT_EQ(a.stage_index, b.stage_index);
  EXPECT_EQ(a.time, b.time);
  EXPECT_EQ(a.discharge_time, b.discharge_time);
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(a.progress, b.progress);
  EXPECT_EQ(a.particles, b.particles);
  EXPECT_EQ(a.discharged, b.discharged);
  EXPECT_EQ(a.error, b.error);
  EXPECT_EQ(a.wall_seconds, b.wall_seconds);
  EXPECT_EQ(a.particle_steps_per_s, b.particle_steps_per_s);
  EXPECT_EQ(a.extra, b.extra);
}

TEST_F(RunFiles, StatusRoundTripsExactly) {
  const RunStatus s = sample_status();
  write_status(dir_.string(), s);
  EXPECT_FALSE(fs::exists(dir_ / "status.json.tmp"));
  expect_same(read_status(dir_.string()), s);

  const nlohmann::json j = nlohmann::json::parse(slurp(path("status.json")));
  EXPECT_FALSE(j.contains("error"));
  EXPECT_EQ(j.at("state"), "running");
  EXPECT_EQ(j.at("step"), 1234567890123LL);
  EXPECT_EQ(j.at("note"), "hello");

  RunStatus failed = s;
  failed.state = RunState::Failed;
  failed.error = "particles.file: no snapshot 000009";
  write_status(dir_.string(), failed);
  expect_same(read_status(dir_.string()), failed);
  EXPECT_EQ(nlohmann::json::parse(slurp(path("status.json"))).at("error"), failed.error);

  // Defaults survive too, and a bare object reads as the defaults.
  expect_same(status_from_json(to_json(RunStatus{})), RunStatus{});
  expect_same(status_from_json(nlohmann::json::object()), RunStatus{});
}

TEST_F(RunFiles, ExtraKeysNeverOverrideFields) {
  RunStatus s;
  s.state = RunState::Paused;
  s.extra = {{"state", "bogus"}, {"time", "later"}, {"id", "r1"}};
  const nlohmann::json j = to_json(s);
  EXPECT_EQ(j.at("state"), "paused");
  EXPECT_EQ(j.at("time"), 0.0);
  EXPECT_EQ(j.at("id"), "r1");
  EXPECT_EQ(status_from_json(j).extra, (nlohmann::json{{"id", "r1"}}));
}

TEST_F(RunFiles, StatusErrorsNameTheFileAndKey) {
  std::string msg = message_of([&] { read_status(dir_.string()); });
  EXPECT_NE(msg.find(path("status.json")), std::string::npos) << msg;

  std::ofstream(path("status.json")) << "{\"state\": \"running\", \"time\": ";
  msg = message_of([&] { read_status(dir_.string()); });
  EXPECT_NE(msg.find(path("status.json")), std::string::npos) << msg;
  EXPECT_NE(msg.find("not valid JSON"), std::string::npos) << msg;

  std::ofstream(path("status.json")) << R"({"state": "running", "time": "soon"})";
  msg = message_of([&] { read_status(dir_.string()); });
  EXPECT_NE(msg.find(path("status.json")), std::string::npos) << msg;
  EXPECT_NE(msg.find("\"time\""), std::string::npos) << msg;

  std::ofstream(path("status.json")) << "[1, 2]";
  msg = message_of([&] { read_status(dir_.string()); });
  EXPECT_NE(msg.find("not a JSON object"), std::string::npos) << msg;

  msg = message_of([&] { write_status((dir_ / "missing").string(), RunStatus{}); });
  EXPECT_NE(msg.find((dir_ / "missing" / "status.json.tmp").string()), std::string::npos) << msg;
}

// A reader polling status.json while it is rewritten sees one whole version or the other.
TEST_F(RunFiles, StatusIsReplacedAtomically) {
  RunStatus a = sample_status();
  RunStatus b = a;
  b.state = RunState::Finished;
  b.stage = std::string(5000, 'x');  // long enough that a torn write would show
  write_status(dir_.string(), a);

  std::atomic<bool> stop{false};
  std::atomic<int> reads{0}, torn{0};
  std::thread reader([&] {
    while (!stop) {
      try {
        const RunStatus r = read_status(dir_.string());
        if (r.state != RunState::Running && !(r.state == RunState::Finished && r.stage == b.stage)) ++torn;
      } catch (const std::exception&) {
        ++torn;
      }
      ++reads;
    }
  });
  for (int k = 0; k < 400; ++k) write_status(dir_.string(), k % 2 == 0 ? b : a);
  while (reads < 50) std::this_thread::yield();
  stop = true;
  reader.join();
  EXPECT_EQ(torn, 0) << "of " << reads << " reads";
  EXPECT_FALSE(fs::exists(dir_ / "status.json.tmp"));
}

TEST_F(RunFiles, JsonFilesArePrettyAndReplaced) {
  const nlohmann::json j = {{"name", "hopper"}, {"stages", {{{"name", "fill"}}}}, {"seed", 7}};
  write_json_file(path("scene.json"), j);
  EXPECT_EQ(slurp(path("scene.json")), j.dump(2) + "\n");
  EXPECT_NE(slurp(path("scene.json")).find("\n  \"name\": \"hopper\""), std::string::npos);
  EXPECT_EQ(read_json_file(path("scene.json")), j);

  write_json_file(path("scene.json"), nlohmann::json{{"seed", 8}});
  EXPECT_EQ(read_json_file(path("scene.json")), (nlohmann::json{{"seed", 8}}));
  EXPECT_FALSE(fs::exists(path("scene.json.tmp")));

  const std::string msg = message_of([&] { read_json_file(path("none.json")); });
  EXPECT_NE(msg.find(path("none.json")), std::string::npos) << msg;
}

TEST_F(RunFiles, SeriesHeaderAndRowsParseBack) {
  std::vector<SeriesRow> rows;
  for (int k = 0; k < 5; ++k) {
    SeriesRow r;
    r.time = 0.1 * k + 1e-4 / 3;
    r.stage = k / 2;
    r.particles = 24000 - k;
    r.discharged = 3000000000LL + k;
    r.kinetic_energy = 1234.56789012345 * (k + 1);
    r.wall_force = Eigen::Vector3d(-1e-12 * k, 3.0e5 / 7, -24000.123456789);
    r.discharge_time = k == 0 ? 0 : r.time - 0.05;
    r.rotational_energy = 1e-300;
    r.potential_energy = -2.5e6 / 3;
    r.elastic_energy = 7.0 / 9;
    r.contacts = 70000 + k;
    r.mass = 24000.0 / 3 - k;
    rows.push_back(r);
  }
  const std::string file = path("series.csv");
  SeriesWriter w(file);
  EXPECT_EQ(w.path(), file);
  // Each row reaches the file before append returns: read it while the writer is open.
  for (std::size_t k = 0; k < rows.size(); ++k) {
    w.append(rows[k]);
    EXPECT_EQ(w.rows(), static_cast<std::int64_t>(k + 1));
    std::istringstream text(slurp(file));
    std::string line;
    std::size_t lines = 0;
    while (std::getline(text, line)) ++lines;
    EXPECT_EQ(lines, k + 2);
  }

  std::istringstream text(slurp(file));
  std::string header;
  std::getline(text, header);
  const std::string spec_prefix =
      "time,stage,particles,discharged,kinetic_energy,wall_force_x,wall_force_y,wall_force_z";
  EXPECT_EQ(header.rfind(spec_prefix, 0), 0u) << header;
  EXPECT_EQ(header, spec_prefix +
                        ",discharge_time,rotational_energy,potential_energy,elastic_energy,"
                        "contacts,mass");
  EXPECT_EQ(header, kSeriesHeader);
  const std::size_t columns = split(header, ',').size();
  EXPECT_EQ(columns, 14u);

  const auto near = [](double want, const std::string& got) {
    const double v = std::strtod(got.c_str(), nullptr);
    return std::abs(v - want) <= 1e-9 * std::abs(want);
  };
  std::string line;
  for (const SeriesRow& r : rows) {
    ASSERT_TRUE(std::getline(text, line));
    const std::vector<std::string> c = split(line, ',');
    ASSERT_EQ(c.size(), columns) << line;
    EXPECT_TRUE(near(r.time, c[0])) << c[0];
    EXPECT_EQ(std::strtoll(c[1].c_str(), nullptr, 10), r.stage);
    EXPECT_EQ(std::strtoll(c[2].c_str(), nullptr, 10), r.particles);
    EXPECT_EQ(std::strtoll(c[3].c_str(), nullptr, 10), r.discharged);
    EXPECT_TRUE(near(r.kinetic_energy, c[4])) << c[4];
    for (int a = 0; a < 3; ++a) EXPECT_TRUE(near(r.wall_force[a], c[5 + a])) << c[5 + a];
    EXPECT_TRUE(near(r.discharge_time, c[8])) << c[8];
    EXPECT_TRUE(near(r.rotational_energy, c[9])) << c[9];
    EXPECT_TRUE(near(r.potential_energy, c[10])) << c[10];
    EXPECT_TRUE(near(r.elastic_energy, c[11])) << c[11];
    EXPECT_EQ(std::strtoll(c[12].c_str(), nullptr, 10), r.contacts);
    EXPECT_TRUE(near(r.mass, c[13])) << c[13];
  }
  EXPECT_FALSE(std::getline(text, line));
}

TEST_F(RunFiles, SeriesReadsBackWhatWasWritten) {
  const std::string file = path("series.csv");
  {
    SeriesWriter w(file);
    for (int k = 0; k < 4; ++k) {
      SeriesRow r;
      r.time = 0.1 * k + 1e-4 / 3;
      r.stage = k / 2;
      r.particles = 2500 - 7 * k;
      r.discharged = 7 * k;
      r.kinetic_energy = 12.5 * k;
      r.wall_force = Eigen::Vector3d(0.5, -1.0 / 3, -2500.25);
      r.discharge_time = r.time - 0.05;
      r.contacts = 6000 + k;
      r.mass = 1843.5 - 0.7 * k;
      w.append(r);
    }
  }
  const std::vector<SeriesRow> rows = read_series(file);
  ASSERT_EQ(rows.size(), 4u);
  // series.csv keeps 10 significant digits.
  EXPECT_NEAR(rows[3].time, 0.3 + 1e-4 / 3, 1e-9);
  EXPECT_EQ(rows[3].stage, 1);
  EXPECT_EQ(rows[3].particles, 2479);
  EXPECT_EQ(rows[3].discharged, 21);
  EXPECT_NEAR(rows[2].wall_force.y(), -1.0 / 3, 1e-9);
  EXPECT_NEAR(rows[3].discharge_time, rows[3].time - 0.05, 1e-9);
  EXPECT_EQ(rows[0].contacts, 6000);
  EXPECT_NEAR(rows[3].mass, 1841.4, 1e-9);
  // The eight columns SPEC.md fixes are enough (discharge_time is then the time), and a last
  // line without its newline (a killed writer's) is left out.
  std::ofstream(path("short.csv"))
      << "time,stage,particles,discharged,kinetic_energy,wall_force_x,wall_force_y,wall_force_z\n"
      << "1.5,0,10,2,0.1,0,0,-10\n"
      << "1.6,0,9,3,0.1,0,0";
  const std::vector<SeriesRow> short_rows = read_series(path("short.csv"));
  ASSERT_EQ(short_rows.size(), 1u);
  EXPECT_EQ(short_rows[0].discharged, 2);
  EXPECT_EQ(short_rows[0].discharge_time, 1.5);
  // A missing column or a field that is not a number: the file is named.
  std::ofstream(path("bad.csv")) << "time,stage,particles\n1,0,3\n";
  EXPECT_NE(message_of([&] { read_series(path("bad.csv")); }).find("bad.csv"), std::string::npos);
  EXPECT_NE(message_of([&] { read_series(path("bad.csv")); }).find("discharged"),
            std::string::npos);
  std::ofstream(path("nan.csv"))
      << "time,stage,particles,discharged,kinetic_energy,wall_force_x,wall_force_y,wall_force_z\n"
      << "1.5,0,10,x,0.1,0,0,-10\n";
  EXPECT_NE(message_of([&] { read_series(path("nan.csv")); }).find("line 2"), std::string::npos);
}

// Rows from a byte offset (GET /api/runs/{id}/series): chunks of at most max_bytes chain by
// `next` to every row once, a last line without its newline waits, a bad offset is refused.
TEST_F(RunFiles, SeriesChunksFromAnOffset) {
  const std::string file = path("series.csv");
  SeriesWriter w(file);
  for (int k = 0; k < 50; ++k) {
    SeriesRow r;
    r.time = 0.1 * k;
    r.discharged = k;
    r.mass = 100 - k;
    w.append(r);
  }
  const SeriesChunk all = read_series_chunk(file, 0);
  EXPECT_EQ(all.columns.size(), 14u);
  EXPECT_EQ(all.columns[3], "discharged");
  EXPECT_EQ(all.rows, 50u);
  EXPECT_FALSE(all.more);
  EXPECT_EQ(all.next, fs::file_size(file));
  EXPECT_EQ(all.data[3][49], 49);
  EXPECT_EQ(all.data[13][0], 100);
  // Small chunks: each stops at a row's end, and together they are the whole.
  std::vector<double> times;
  std::uint64_t at = 0;
  int calls = 0;
  for (bool more = true; more; ++calls) {
    const SeriesChunk c = read_series_chunk(file, at, 200);
    for (double t : c.data[0]) times.push_back(t);
    at = c.next;
    more = c.more;
  }
  EXPECT_GT(calls, 5);
  EXPECT_EQ(times, all.data[0]);
  // A limit below one row still gives a row.
  EXPECT_EQ(read_series_chunk(file, 0, 10).rows, 1u);
  // Nothing new, then a half-written row waits for its newline.
  EXPECT_EQ(read_series_chunk(file, at).rows, 0u);
  w.close();
  std::ofstream(file, std::ios::app) << "5.0,0,0,50,0,0,0,0,5.0,0,0,0,0";
  const SeriesChunk half = read_series_chunk(file, at);
  EXPECT_EQ(half.rows, 0u);
  EXPECT_EQ(half.next, at);
  std::ofstream(file, std::ios::app) << ",50\n";
  EXPECT_EQ(read_series_chunk(file, at).rows, 1u);
  EXPECT_THROW(read_series_chunk(file, at + 1), std::invalid_argument);
  EXPECT_THROW(read_series_chunk(file, 3), std::invalid_argument);
  EXPECT_THROW(read_series_chunk(file, fs::file_size(file) + 1), std::invalid_argument);
}

TEST_F(RunFiles, SeriesWriterMovesClosesAndReportsErrors) {
  SeriesWriter a(path("series.csv"));
  a.append(SeriesRow{});
  SeriesWriter b(std::move(a));
  b.append(SeriesRow{});
  EXPECT_EQ(b.rows(), 2);
  b.close();
  std::string msg = message_of([&] { b.append(SeriesRow{}); });
  EXPECT_NE(msg.find(path("series.csv")), std::string::npos) << msg;
  EXPECT_EQ(slurp(path("series.csv")), std::string(kSeriesHeader) +
                                           "\n0,0,0,0,0,0,0,0,0,0,0,0,0,0\n"
                                           "0,0,0,0,0,0,0,0,0,0,0,0,0,0\n");

  msg = message_of([&] { SeriesWriter bad(path("no_dir/series.csv")); });
  EXPECT_NE(msg.find(path("no_dir/series.csv")), std::string::npos) << msg;

  if (fs::exists("/dev/full")) {  // every write fails with ENOSPC: the header already
    msg = message_of([&] { SeriesWriter full("/dev/full"); });
    EXPECT_NE(msg.find("/dev/full: cannot write the header"), std::string::npos) << msg;
  }
}

}  // namespace
}  // namespace hopper
