// snapshots.h5: exact round trips, layout, choosing a snapshot, errors, waiting for a lock, and
// crash safety against SIGKILL (after appends and at random moments during them).
#include <H5Cpp.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <thread>

#include "io/snapshot_h5.hpp"
#include "tests/support/temp_dir.hpp"

namespace hopper {
namespace {

namespace fs = std::filesystem;

class SnapshotH5 : public ::testing::Test {
 protected:
  const test::TempDir temp_{"hopper_snapshot_h5"};
  const fs::path dir_ = temp_.path();
  const std::string path_ = (dir_ / "snapshots.h5").string();
};

// Deterministic content from `seed`, with values that do not round-trip unless every bit is
// kept.
Snapshot make_snapshot(int seed, std::size_t n, bool contacts, std::size_t m = 0) {
  std::mt19937_64 rng(static_cast<std::uint64_t>(seed) * 7919 + 1);
  std::uniform_real_distribution<double> u(-10, 10);
  const auto vec = [&] { return Eigen::Vector3d(u(rng), u(rng), u(rng)); };
  Snapshot s;
  s.time = 0.25 * seed + 1.0 / 3.0;
  s.discharge_time = s.time - 0.125;
  s.step = 1000003LL * seed + 7;
  for (std::size_t k = 0; k < n; ++k) {
    s.id.push_back(static_cast<std::int64_t>(k * 3) + seed);
    s.radius.push_back(0.4 + 0.1 * std::abs(u(rng)) / 10);
    s.position.push_back(vec());
    s.velocity.push_back(vec());
    s.angular_velocity.push_back(vec());
  }
  s.has_contacts = contacts;
  for (std::size_t k = 0; contacts && k < m; ++k) {
    ContactRecord c;
    c.i = static_cast<std::int64_t>(k % (n + 1));
    if (k % 5 == 0) {
      c.j = -1;
      c.wall = static_cast<int>(k % 3);
    } else {
      c.j = static_cast<std::int64_t>(k + 1);
    }
    c.force = vec();
    c.normal_force = vec();
    c.torque_i = vec();
    c.torque_j = c.j == -1 ? Eigen::Vector3d::Zero() : vec();
    c.point = vec();
    s.contacts.push_back(c);
  }
  return s;
}

// Exact equality, as a predicate so that a large mismatch does not print thousands of lines.
::testing::AssertionResult same(const Snapshot& a, const Snapshot& b) {
  if (a.time != b.time || a.discharge_time != b.discharge_time || a.step != b.step) {
    return ::testing::AssertionFailure() << "attributes differ";
  }
  if (a.id != b.id) return ::testing::AssertionFailure() << "id differs";
  if (a.radius != b.radius) return ::testing::AssertionFailure() << "radius differs";
  if (a.position != b.position) return ::testing::AssertionFailure() << "position differs";
  if (a.velocity != b.velocity) return ::testing::AssertionFailure() << "velocity differs";
  if (a.angular_velocity != b.angular_velocity) {
    return ::testing::AssertionFailure() << "angular_velocity differs";
  }
  if (a.has_contacts != b.has_contacts) return ::testing::AssertionFailure() << "has_contacts";
  if (a.contacts.size() != b.contacts.size()) {
    return ::testing::AssertionFailure()
           << "contacts: " << a.contacts.size() << " vs " << b.contacts.size();
  }
  for (std::size_t k = 0; k < a.contacts.size(); ++k) {
    const ContactRecord& x = a.contacts[k];
    const ContactRecord& y = b.contacts[k];
    if (x.i != y.i || x.j != y.j || x.wall != y.wall || x.force != y.force ||
        x.normal_force != y.normal_force || x.torque_i != y.torque_i || x.torque_j != y.torque_j ||
        x.point != y.point) {
      return ::testing::AssertionFailure() << "contact " << k << " differs";
    }
  }
  return ::testing::AssertionSuccess();
}

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "(no exception)";
}

TEST_F(SnapshotH5, RoundTripIsExact) {
  const std::vector<Snapshot> written = {
      make_snapshot(0, 0, false),            // no particles at all
      make_snapshot(1, 5, true, 7),          // small, with contacts
      make_snapshot(2, 3, true, 0),          // contacts stored but none
      make_snapshot(3, 0, true, 0),          // nothing at all, with a contacts group
      make_snapshot(4, 4096, false),         // largest contiguous
      make_snapshot(5, 4097, true, 4097),    // smallest chunked
      make_snapshot(6, 24000, true, 70000),  // chunked over more than one chunk
  };
  SnapshotWriter w(path_);
  EXPECT_EQ(w.count(), 0);
  EXPECT_EQ(w.path(), path_);
  for (const Snapshot& s : written) w.append(s);
  EXPECT_EQ(w.count(), static_cast<int>(written.size()));

  const std::vector<SnapshotInfo> infos = list_snapshots(path_);
  ASSERT_EQ(infos.size(), written.size());
  for (std::size_t k = 0; k < written.size(); ++k) {
    char key[24];
    std::snprintf(key, sizeof key, "%06zu", k);
    EXPECT_EQ(infos[k].key, key);
    EXPECT_EQ(infos[k].time, written[k].time);
    EXPECT_EQ(infos[k].discharge_time, written[k].discharge_time);
    EXPECT_TRUE(same(read_snapshot(path_, key), written[k])) << "snapshot " << key;
  }
}

TEST_F(SnapshotH5, LayoutAndTypes) {
  SnapshotWriter w(path_);
  w.append(make_snapshot(0, 0, true, 0));
  w.append(make_snapshot(1, 10, true, 10));
  w.append(make_snapshot(2, 5000, true, 5000));

  H5::H5File f(path_, H5F_ACC_RDONLY);
  const auto dims = [&](const std::string& name) {
    H5::DataSpace sp = f.openDataSet(name).getSpace();
    std::vector<hsize_t> d(static_cast<std::size_t>(sp.getSimpleExtentNdims()));
    sp.getSimpleExtentDims(d.data());
    return d;
  };
  const auto type_is = [&](const std::string& name, const H5::PredType& t) {
    return f.openDataSet(name).getDataType() == t;
  };
  const auto layout = [&](const std::string& name) {
    return f.openDataSet(name).getCreatePlist().getLayout();
  };
  // Zero rows: explicit {0} and {0, 3} extents.
  EXPECT_EQ(dims("/snapshots/000000/id"), std::vector<hsize_t>{0});
  EXPECT_EQ(dims("/snapshots/000000/position"), (std::vector<hsize_t>{0, 3}));
  EXPECT_EQ(dims("/snapshots/000000/contacts/i"), std::vector<hsize_t>{0});
  EXPECT_EQ(dims("/snapshots/000000/contacts/point"), (std::vector<hsize_t>{0, 3}));
  EXPECT_EQ(dims("/snapshots/000001/angular_velocity"), (std::vector<hsize_t>{10, 3}));

  const std::string s = "/snapshots/000001/";
  EXPECT_TRUE(type_is(s + "id", H5::PredType::STD_I64LE));
  EXPECT_TRUE(type_is(s + "radius", H5::PredType::IEEE_F64LE));
  EXPECT_TRUE(type_is(s + "velocity", H5::PredType::IEEE_F64LE));
  EXPECT_TRUE(type_is(s + "contacts/i", H5::PredType::STD_I64LE));
  EXPECT_TRUE(type_is(s + "contacts/j", H5::PredType::STD_I64LE));
  EXPECT_TRUE(type_is(s + "contacts/wall", H5::PredType::STD_I32LE));
  EXPECT_TRUE(type_is(s + "contacts/torque_j", H5::PredType::IEEE_F64LE));
  H5::Group g = f.openGroup("/snapshots/000001");
  EXPECT_TRUE(g.openAttribute("time").getDataType() == H5::PredType::IEEE_F64LE);
  EXPECT_TRUE(g.openAttribute("discharge_time").getDataType() == H5::PredType::IEEE_F64LE);
  EXPECT_TRUE(g.openAttribute("step").getDataType() == H5::PredType::STD_I64LE);

  // Small datasets are contiguous; large integer ones chunked and compressed.
  EXPECT_EQ(layout(s + "position"), H5D_CONTIGUOUS);
  EXPECT_EQ(layout(s + "id"), H5D_CONTIGUOUS);
  EXPECT_EQ(layout(s + "contacts/i"), H5D_CONTIGUOUS);
  for (const char* name : {"id", "contacts/i", "contacts/j", "contacts/wall"}) {
    H5::DSetCreatPropList big =
        f.openDataSet(std::string("/snapshots/000002/") + name).getCreatePlist();
    EXPECT_EQ(big.getLayout(), H5D_CHUNKED) << name;
    EXPECT_EQ(big.getNfilters(), 2) << name;  // shuffle + deflate
  }
}

TEST_F(SnapshotH5, ChoosingTheSnapshotForParticles) {
  SnapshotWriter w(path_);
  std::vector<Snapshot> written;
  for (int k = 0; k < 4; ++k) {
    written.push_back(make_snapshot(k, static_cast<std::size_t>(3 + k), k % 2 == 1, 4));
    w.append(written.back());  // times 1/3, 7/12, 5/6, 13/12
  }
  const auto check = [&](const std::string& which, int expected) {
    SCOPED_TRACE(which);
    const std::vector<ParticleInit> p = read_particles_from_snapshot(path_, which);
    const Snapshot& s = written[static_cast<std::size_t>(expected)];
    ASSERT_EQ(p.size(), s.id.size());
    for (std::size_t k = 0; k < p.size(); ++k) {
      EXPECT_EQ(p[k].diameter, 2 * s.radius[k]);
      for (int a = 0; a < 3; ++a) {
        EXPECT_EQ(p[k].position[a], s.position[k][a]);
        EXPECT_EQ(p[k].velocity[a], s.velocity[k][a]);
        EXPECT_EQ(p[k].angular_velocity[a], s.angular_velocity[k][a]);
      }
    }
  };
  check("", 3);
  check("last", 3);
  check("first", 0);
  check("000002", 2);
  check("t=0.6", 1);
  check("t=0.8", 2);
  check("t=100", 3);
  check("t=-5", 0);
  check("t=0.3333", 0);
}

TEST_F(SnapshotH5, ErrorsNameTheFileAndTheKey) {
  {
    SnapshotWriter w(path_);
    for (int k = 0; k < 5; ++k) w.append(make_snapshot(k, 2, false));
  }
  std::string msg = message_of([&] { read_snapshot(path_, "000009"); });
  EXPECT_NE(msg.find(path_), std::string::npos) << msg;
  EXPECT_NE(msg.find("no snapshot 000009 (has 000000..000004)"), std::string::npos) << msg;

  msg = message_of([&] { read_particles_from_snapshot(path_, "000042"); });
  EXPECT_NE(msg.find(path_), std::string::npos) << msg;
  EXPECT_NE(msg.find("no snapshot 000042"), std::string::npos) << msg;

  msg = message_of([&] { read_snapshot(path_, "../snapshots/000001"); });
  EXPECT_NE(msg.find("no snapshot ../snapshots/000001"), std::string::npos) << msg;

  msg = message_of([&] { read_particles_from_snapshot(path_, "t=soon"); });
  EXPECT_NE(msg.find(path_), std::string::npos) << msg;
  EXPECT_NE(msg.find("t=soon"), std::string::npos) << msg;

  const std::string missing = (dir_ / "nothing.h5").string();
  SnapshotWriter removed(missing);
  fs::remove(missing);
  for (const auto& f : std::vector<std::function<void()>>{
           [&] { list_snapshots(missing); }, [&] { read_snapshot(missing, "000000"); },
           [&] { read_particles_from_snapshot(missing, ""); },
           [&] { removed.append(Snapshot{}); }}) {
    msg = message_of(f);
    EXPECT_NE(msg.find(missing), std::string::npos) << msg;
    EXPECT_NE(msg.find("no such file"), std::string::npos) << msg;
  }
  msg = message_of([&] { SnapshotWriter((dir_ / "no_dir" / "x.h5").string()); });
  EXPECT_NE(msg.find("no_dir/x.h5: cannot create the file"), std::string::npos) << msg;

  const std::string empty = (dir_ / "empty.h5").string();
  { SnapshotWriter create(empty); }
  EXPECT_TRUE(list_snapshots(empty).empty());
  msg = message_of([&] { read_particles_from_snapshot(empty, "last"); });
  EXPECT_NE(msg.find(empty), std::string::npos) << msg;
  EXPECT_NE(msg.find("no snapshots"), std::string::npos) << msg;
  msg = message_of([&] { read_snapshot(empty, "000000"); });
  EXPECT_NE(msg.find("no snapshot 000000 (the file has no snapshots)"), std::string::npos) << msg;

  const std::string text = (dir_ / "text.h5").string();
  std::ofstream(text) << "not hdf5\n";
  msg = message_of([&] { list_snapshots(text); });
  EXPECT_NE(msg.find(text), std::string::npos) << msg;

  // A snapshot whose arrays disagree is refused before anything is written.
  SnapshotWriter w(path_);
  Snapshot bad = make_snapshot(1, 3, false);
  bad.radius.pop_back();
  msg = message_of([&] { w.append(bad); });
  EXPECT_NE(msg.find("unequal length"), std::string::npos) << msg;
  EXPECT_EQ(w.count(), 0);
  EXPECT_TRUE(list_snapshots(path_).empty());
}

// A reader's lock (HDF5 holds flock() on an open file) makes the writer wait, not fail.
TEST_F(SnapshotH5, AppendWaitsForAReadersLock) {
  const char* locking = std::getenv("HDF5_USE_FILE_LOCKING");
  if (locking != nullptr && std::string(locking) == "FALSE") GTEST_SKIP() << "locking off";
  SnapshotWriter w(path_);
  w.append(make_snapshot(0, 3, false));

  const int fd = ::open(path_.c_str(), O_RDONLY);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::flock(fd, LOCK_SH), 0);
  std::thread release([fd] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    ::close(fd);
  });
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_NO_THROW(w.append(make_snapshot(1, 3, false)));
  const double waited =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  release.join();
  EXPECT_GT(waited, 0.2);
  EXPECT_EQ(list_snapshots(path_).size(), 2u);

  // The same within the process: an open read-only H5File makes an RDWR open fail.
  std::atomic<bool> opened{false};
  std::thread reader([&] {
    H5::H5File f(path_, H5F_ACC_RDONLY);
    opened = true;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  });
  while (!opened) std::this_thread::yield();
  EXPECT_NO_THROW(w.append(make_snapshot(2, 3, false)));
  reader.join();
  EXPECT_EQ(list_snapshots(path_).size(), 3u);
}

// The child appends three snapshots and kills itself: all three read back.
TEST_F(SnapshotH5, SurvivesSigkillAfterAppends) {
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    try {
      SnapshotWriter w(path_);
      for (int k = 0; k < 3; ++k) w.append(make_snapshot(k, 100, k == 1, 300));
    } catch (...) {
      ::_exit(2);
    }
    ::kill(::getpid(), SIGKILL);
    ::_exit(3);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(status)) << "child exit code " << WEXITSTATUS(status);
  ASSERT_EQ(WTERMSIG(status), SIGKILL);
  const std::vector<SnapshotInfo> infos = list_snapshots(path_);
  ASSERT_EQ(infos.size(), 3u);
  for (int k = 0; k < 3; ++k) {
    EXPECT_TRUE(same(read_snapshot(path_, infos[static_cast<std::size_t>(k)].key),
                     make_snapshot(k, 100, k == 1, 300)));
  }
}

// The snapshots of the random-kill test, cycled: sizes vary so that kills land in small and
// large (chunked, compressed) appends.
std::vector<Snapshot> kill_test_snapshots() {
  std::vector<Snapshot> out;
  for (int k = 0; k < 6; ++k) {
    const std::size_t n = k % 3 == 0 ? 6000 : 300;
    out.push_back(make_snapshot(k, n, k % 2 == 0, 2 * n));
  }
  return out;
}

// The parent kills the appending child at a random moment. Every snapshot whose append had
// returned must read back exactly; the one being written may be listed or not, readable or not.
TEST_F(SnapshotH5, SurvivesSigkillAtRandomMoments) {
  const unsigned seed = std::random_device{}();
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> delay_us(0, 30000);
  RecordProperty("seed", static_cast<int>(seed));
  const std::vector<Snapshot> content = kill_test_snapshots();
  int trials = 0, total_completed = 0, listed_beyond_report = 0, incomplete_set_apart = 0;
  const auto start = std::chrono::steady_clock::now();
  while (trials < 40 && std::chrono::steady_clock::now() - start < std::chrono::seconds(2)) {
    ++trials;
    const std::string path = (dir_ / ("kill" + std::to_string(trials) + ".h5")).string();
    int pipe_fd[2];
    ASSERT_EQ(::pipe(pipe_fd), 0);
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      // Appends as fast as it can, reporting each completed one on the pipe; stops by itself
      // after 3 s (or 10,000 appends) should the parent not kill it.
      ::close(pipe_fd[0]);
      const auto child_start = std::chrono::steady_clock::now();
      try {
        SnapshotWriter w(path);
        for (int k = 0;
             k < 10000 && std::chrono::steady_clock::now() - child_start < std::chrono::seconds(3);
             ++k) {
          w.append(content[static_cast<std::size_t>(k) % content.size()]);
          if (::write(pipe_fd[1], &k, sizeof k) != sizeof k) ::_exit(4);
        }
      } catch (...) {
        ::_exit(2);
      }
      ::_exit(0);
    }
    ::close(pipe_fd[1]);
    int k = -1;
    // Kill only after the first append returned, then after a random delay.
    ASSERT_EQ(::read(pipe_fd[0], &k, sizeof k), static_cast<ssize_t>(sizeof k));
    std::this_thread::sleep_for(std::chrono::microseconds(delay_us(rng)));
    ::kill(pid, SIGKILL);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFSIGNALED(status)) << "child exit code " << WEXITSTATUS(status);
    int completed = 1;
    while (::read(pipe_fd[0], &k, sizeof k) == static_cast<ssize_t>(sizeof k)) ++completed;
    ::close(pipe_fd[0]);
    total_completed += completed;

    // Links under /snapshots, the partly written one included.
    hsize_t linked = 0;
    ASSERT_NO_THROW(linked = H5::H5File(path, H5F_ACC_RDONLY).openGroup("snapshots").getNumObjs())
        << "trial " << trials << ", seed " << seed;
    std::vector<SnapshotInfo> infos;
    ASSERT_NO_THROW(infos = list_snapshots(path)) << "trial " << trials << ", seed " << seed;
    const auto done = static_cast<std::size_t>(completed);
    ASSERT_GE(infos.size(), done) << "trial " << trials << ", seed " << seed;
    ASSERT_LE(infos.size(), done + 1) << "trial " << trials << ", seed " << seed;
    // Every listed snapshot is whole: the completed ones and, when the kill came after the
    // file was closed but before the child reported it, one more.
    for (std::size_t j = 0; j < infos.size(); ++j) {
      Snapshot s;
      ASSERT_NO_THROW(s = read_snapshot(path, infos[j].key))
          << "trial " << trials << ", snapshot " << j << ", seed " << seed;
      EXPECT_TRUE(same(s, content[j % content.size()]))
          << "trial " << trials << ", snapshot " << j << ", seed " << seed;
    }
    if (infos.size() > done) ++listed_beyond_report;
    if (linked > infos.size()) {
      ++incomplete_set_apart;
      const std::string key = [&] {
        char buf[24];
        std::snprintf(buf, sizeof buf, "%06zu", infos.size());
        return std::string(buf);
      }();
      const std::string msg = message_of([&] { read_snapshot(path, key); });
      EXPECT_NE(msg.find("snapshot " + key + " is incomplete"), std::string::npos) << msg;
    }
    fs::remove(path);
  }
  std::printf(
      "[ random kill ] %d trials (seed %u): %d appends had returned before the kills; "
      "%d kills came after a close and before the report; %d left a partly written "
      "last snapshot, which list_snapshots set apart\n",
      trials, seed, total_completed, listed_beyond_report, incomplete_set_apart);
  RecordProperty("incomplete_set_apart", incomplete_set_apart);
}

}  // namespace
}  // namespace hopper
