// Faults a run must survive (issue "every failure ends the run cleanly"): the disk filling up
// during a snapshot or checkpoint write (a file-size limit, RLIMIT_FSIZE: a write past it fails
// with EFBIG as on a full disk), and a reader holding snapshots.h5 open (h5py) for longer than
// the writer waits for it. Each: `hopper run` ends as failed (exit 1, status.json "failed",
// kind input_output) with a message naming the file and what to do; everything written before
// reads back as the run never interrupted wrote it; and once the cause is gone, `hopper resume`
// continues from the last checkpoint to the bit the run never interrupted.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include "io/checkpoint_h5.hpp"
#include "io/run_files.hpp"
#include "io/snapshot_h5.hpp"
#include "tests/support/resume.hpp"
#include "tests/support/run_compare.hpp"

namespace hopper {
namespace {

namespace fs = std::filesystem;
using Faults = test::ResumeFixture;
using test::Process;
using nlohmann::json;

// The snapshots written before the failure are the reference run's, to the bit.
void expect_snapshots_are_the_references(const fs::path& out, const fs::path& ref) {
  const std::vector<SnapshotInfo> got = list_snapshots((out / "snapshots.h5").string());
  const std::vector<SnapshotInfo> want = list_snapshots((ref / "snapshots.h5").string());
  ASSERT_LE(got.size(), want.size());
  for (std::size_t k = 0; k < got.size(); ++k) {
    const Snapshot a = read_snapshot((out / "snapshots.h5").string(), got[k].key);
    const Snapshot b = read_snapshot((ref / "snapshots.h5").string(), want[k].key);
    EXPECT_TRUE(a.time == b.time && test::same_bits(a.position, b.position) &&
                test::same_bits(a.velocity, b.velocity) && test::same_contacts(a.contacts, b.contacts))
        << "snapshot " << got[k].key;
  }
}

// Runs the scene with every file limited to `limit` bytes; checks the failure, what is left,
// and the resume. Returns the error message.
std::string fail_and_resume(const fs::path& out, const std::string& scene, const fs::path& ref,
                            long long limit) {
  fs::create_directories(out);
  const pid_t pid = test::spawn_hopper_file_limit(
      {"run", scene, "--out", out.string(), "--threads", "2"}, out, limit);
  const Process p = test::wait_for(pid, out);
  EXPECT_EQ(p.exit_code, 1) << p.err;
  const RunStatus st = read_status(out.string());
  EXPECT_EQ(st.state, RunState::Failed);
  EXPECT_EQ(st.failure, FailureKind::InputOutput);
  EXPECT_NE(p.err.find(st.error.substr(0, 40)), std::string::npos) << "the message is printed too";
  EXPECT_FALSE(fs::exists(out / "checkpoint.h5.writing")) << "a failed checkpoint is removed";
  // Whatever was written before stays readable: series.csv's rows, the snapshots, the
  // checkpoint (the last one written whole).
  const std::string series = test::slurp(out / "series.csv");
  EXPECT_FALSE(series.empty());
  EXPECT_EQ(series.back(), '\n');
  expect_snapshots_are_the_references(out, ref);
  EXPECT_NO_THROW(read_checkpoint((out / "checkpoint.h5").string()));
  // The cause gone (no limit), the run resumes to the result of the run never interrupted.
  const Process r = test::run_hopper({"resume", out.string(), "--threads", "1"}, out);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  test::expect_same_run(ref, out, "failed at a file size limit of " + std::to_string(limit) +
                                      " bytes, then resumed");
  return st.error;
}

// The largest size a file of the reference run reached, by name.
std::uintmax_t size_of(const fs::path& p) {
  std::error_code ec;
  const auto s = fs::file_size(p, ec);
  return ec ? 0 : s;
}

TEST_F(Faults, DiskFullDuringASnapshotWrite) {
  // 85 % of the final snapshots.h5 (1.4 MB, 126 kB a snapshot): the last snapshots do not fit,
  // while every checkpoint (at most about 0.76 MB, with the averaging's pending samples) and
  // every other file does.
  const std::uintmax_t snapshots = size_of(reference() / "snapshots.h5");
  ASSERT_GT(snapshots, 0u);
  const long long limit = static_cast<long long>(snapshots * 85 / 100);
  const std::string error = fail_and_resume(dir_->path() / "snapshot_full", scene_path_,
                                            reference(), limit);
  EXPECT_NE(error.find("snapshots.h5"), std::string::npos) << error;
  EXPECT_NE(error.find("disk"), std::string::npos) << "says what to look at: " << error;
  std::printf("[ measured ] limit %lld bytes: %s\n", limit, error.c_str());
}

TEST_F(Faults, DiskFullDuringACheckpointWrite) {
  // Snapshots only at the render times (3 of about 140 kB); checkpoints of 145-170 kB, and up
  // to 550 kB while the averaging holds a window's samples: at 350 kB a checkpoint in the first
  // averaging window is the first write that does not fit.
  const fs::path dir = dir_->path() / "checkpoint_full";
  fs::create_directories(dir);
  json scene = test::resume_scene();
  scene["output"]["snapshot_interval"] = 0;
  const std::string path = (dir / "scene.json").string();
  write_json_file(path, scene);
  RunOptions o;
  o.out_dir = (dir / "reference").string();
  o.threads = 2;
  ASSERT_EQ(run_scene(load_scene_file(path, {}), o).state, RunState::Finished);
  const long long limit = 350'000;
  const std::string error = fail_and_resume(dir / "out", path, dir / "reference", limit);
  EXPECT_NE(error.find("checkpoint"), std::string::npos) << error;
  EXPECT_NE(error.find("disk"), std::string::npos) << "says what to look at: " << error;
  std::printf("[ measured ] limit %lld bytes: %s\n", limit, error.c_str());
}

// h5py holds snapshots.h5 open (a shared lock) from the second snapshot on until the run has
// ended; the writer waits for it 1.5 s here (10 s by default), then the run fails saying who
// holds the file.
TEST_F(Faults, AReaderHoldingSnapshotsOpenLongerThanTheWriterWaits) {
  const fs::path out = dir_->path() / "held";
  fs::create_directories(out);
  const std::string script = R"(
import h5py, os, sys, time
path = sys.argv[1]
deadline = time.time() + 120
while time.time() < deadline:
    try:
        f = h5py.File(path, 'r')
    except Exception:
        time.sleep(0.02)
        continue
    n = len(f['snapshots'])
    if n >= 2:
        print('holding with', n, 'snapshots', flush=True)
        # Until the run has ended (the test then makes the release file), at most 300 s.
        release = time.time() + 300
        while not os.path.exists(sys.argv[2]) and time.time() < release:
            time.sleep(0.05)
        f.close()
        sys.exit(0)
    f.close()
    time.sleep(0.02)
sys.exit(1)
)";
  std::ofstream(out.parent_path() / "hold.py") << script;
  setenv("HOPPER_TEST_BUSY_WAIT_MS", "1500", 1);
  const pid_t pid = test::spawn_hopper({"run", scene_path_, "--out", out.string(), "--threads", "2"}, out);
  unsetenv("HOPPER_TEST_BUSY_WAIT_MS");
  int reader = -1;
  std::thread hold([&] {
    // The system python3 (python3-h5py), which a python3 earlier on PATH may hide.
    const std::string cmd = "/usr/bin/python3 " + (out.parent_path() / "hold.py").string() + " " +
                            (out / "snapshots.h5").string() + " " +
                            (out.parent_path() / "release").string() + " > " +
                            (out.parent_path() / "hold.txt").string() + " 2>&1";
    reader = std::system(cmd.c_str());
  });
  const Process p = test::wait_for(pid, out);
  std::ofstream(out.parent_path() / "release") << "done\n";
  hold.join();
  ASSERT_EQ(reader, 0) << test::slurp(out.parent_path() / "hold.txt");
  EXPECT_EQ(p.exit_code, 1) << p.err;
  const RunStatus st = read_status(out.string());
  EXPECT_EQ(st.state, RunState::Failed);
  EXPECT_EQ(st.failure, FailureKind::InputOutput);
  EXPECT_NE(st.error.find("snapshots.h5"), std::string::npos) << st.error;
  EXPECT_NE(st.error.find("another program"), std::string::npos) << st.error;
  EXPECT_NE(st.error.find("locking=False"), std::string::npos) << "says how to read it: " << st.error;
  expect_snapshots_are_the_references(out, reference());
  const Process r = test::run_hopper({"resume", out.string()}, out);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  test::expect_same_run(reference(), out, "failed on a held snapshots.h5, then resumed");
  std::printf("[ measured ] %s\n", st.error.c_str());
}

}  // namespace
}  // namespace hopper
