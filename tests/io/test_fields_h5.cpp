// fields.h5: exact round trips, the layout of SPEC.md (read by h5py too), only the datasets
// present, errors naming the file, a last frame left incomplete, and survival of SIGKILL.
#include <H5Cpp.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <thread>

#include "io/fields_h5.hpp"
#include "tests/support/temp_dir.hpp"
#include "tests/support/text_file.hpp"

namespace hopper {
namespace {

namespace fs = std::filesystem;

class FieldsH5 : public ::testing::Test {
 protected:
  const test::TempDir temp_{"hopper_fields_h5", test::TempDir::IfTestFailed};
  const fs::path dir_ = temp_.path();
  const std::string path_ = (dir_ / "fields.h5").string();
};

std::vector<double> grid(std::size_t n, double first, double step) {
  std::vector<double> v(n);
  for (std::size_t k = 0; k < n; ++k) v[k] = first + step * static_cast<double>(k);
  return v;
}

// A frame on an nz x nr grid whose values do not round-trip unless every bit is kept; `all`
// false leaves out the stress and couple stress families and spin supply.
FieldFrame make_frame(int seed, std::size_t nr, std::size_t nz, bool all = true) {
  std::mt19937_64 rng(static_cast<std::uint64_t>(seed) * 104729 + 3);
  std::uniform_real_distribution<double> u(-5, 5);
  FieldFrame f;
  f.time = 3.0 + seed / 3.0;
  f.discharge_time = seed / 3.0;
  f.nr = nr;
  f.nz = nz;
  f.r = grid(nr, 0, 0.5);
  f.z = grid(nz, -1, 0.5);
  const std::size_t n = nr * nz;
  const auto fill = [&](std::vector<double>& v, std::size_t c) {
    v.resize(n * c);
    for (double& x : v) x = u(rng);
  };
  fill(f.density, 1);
  fill(f.velocity, 3);
  fill(f.angular_velocity, 3);
  f.present = FieldSelection{true, true, true, all, all, all};
  if (all) {
    fill(f.spin_supply, 3);
    for (auto* v :
         {&f.stress, &f.stress_kinetic, &f.stress_contact, &f.stress_wall, &f.couple_stress,
          &f.couple_stress_kinetic, &f.couple_stress_contact, &f.couple_stress_wall}) {
      fill(*v, 9);
    }
  }
  return f;
}

FieldsFileAttributes file_attributes() { return {"sb", 2.0, 0.5, 0.1, 8, false, 0.5}; }

FrameAttributes frame_attributes(double requested, bool complete) {
  FrameAttributes a;
  a.kernel = "sb";
  a.spatial_width = 2.0;
  a.temporal_width = 0.5;
  a.sample_interval = 0.1;
  a.requested_time = requested;
  a.samples = 9;
  a.complete = complete;
  return a;
}

bool bits_equal(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0);
}

// One grid point across frames: every dataset's components there, bit for bit those of the
// whole frame, for each frame in order (the second without stresses), and the read-only
// selection of read_field_frame.
TEST_F(FieldsH5, OnePointOfEveryFrame) {
  const std::size_t nr = 5, nz = 7, ir = 3, iz = 4;
  FieldsWriter w(path_, grid(nr, 0, 0.5), grid(nz, -1, 0.5), file_attributes());
  const FieldFrame a = make_frame(1, nr, nz), b = make_frame(2, nr, nz, false);
  w.append(a, frame_attributes(1.0 / 3.0, true));
  w.append(b, frame_attributes(2.0 / 3.0, false));
  const FieldPointSeries p = read_field_point(path_, ir, iz);
  EXPECT_EQ(p.ir, ir);
  EXPECT_EQ(p.iz, iz);
  EXPECT_EQ(p.r, 1.5);
  EXPECT_EQ(p.z, 1.0);
  ASSERT_EQ(p.frames.size(), 2u);
  EXPECT_EQ(p.frames[0].info.key, "000000");
  EXPECT_EQ(p.frames[1].info.discharge_time, b.discharge_time);
  EXPECT_EQ(p.frames[1].info.requested_time, 2.0 / 3.0);
  EXPECT_FALSE(p.frames[1].info.complete);
  const std::size_t at = iz * nr + ir;
  const auto point_of = [&](const std::vector<double>& v, std::size_t c) {
    return std::vector<double>(v.begin() + static_cast<std::ptrdiff_t>(at * c),
                               v.begin() + static_cast<std::ptrdiff_t>((at + 1) * c));
  };
  for (std::size_t f = 0; f < 2; ++f) {
    const FieldFrame& whole = f == 0 ? a : b;
    const std::vector<FieldPointValues>& got = p.frames[f].fields;
    ASSERT_EQ(got.size(), f == 0 ? 12u : 3u);
    EXPECT_EQ(got[0].name, "density");
    EXPECT_TRUE(bits_equal(got[0].values, point_of(whole.density, 1)));
    EXPECT_EQ(got[1].name, "velocity");
    EXPECT_TRUE(bits_equal(got[1].values, point_of(whole.velocity, 3)));
    if (f == 0) {
      EXPECT_EQ(got[4].name, "stress");
      EXPECT_TRUE(bits_equal(got[4].values, point_of(whole.stress, 9)));
      EXPECT_EQ(got[11].name, "couple_stress_wall");
      EXPECT_TRUE(bits_equal(got[11].values, point_of(whole.couple_stress_wall, 9)));
    }
  }
  EXPECT_THROW(read_field_point(path_, nr, 0), std::runtime_error);
  EXPECT_THROW(read_field_point((dir_ / "none.h5").string(), 0, 0), std::runtime_error);

  const FieldSelection density{true, false, false, false, false, false};
  const StoredFieldFrame d = read_field_frame(path_, "000000", &density);
  EXPECT_TRUE(bits_equal(d.frame.density, a.density));
  EXPECT_TRUE(d.frame.velocity.empty());
  EXPECT_TRUE(d.frame.stress_kinetic.empty());
  EXPECT_FALSE(d.frame.present.velocity);
}

TEST_F(FieldsH5, RoundTripIsExact) {
  const std::size_t nr = 5, nz = 7;
  FieldsWriter w(path_, grid(nr, 0, 0.5), grid(nz, -1, 0.5), file_attributes());
  const FieldFrame a = make_frame(1, nr, nz), b = make_frame(2, nr, nz, false);
  w.append(a, frame_attributes(1.0 / 3.0, true));
  w.append(b, frame_attributes(2.0 / 3.0, false));
  EXPECT_EQ(w.count(), 2);

  const std::vector<FieldFrameInfo> frames = list_field_frames(path_);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[0].key, "000000");
  EXPECT_EQ(frames[1].key, "000001");
  EXPECT_EQ(frames[0].time, a.time);
  EXPECT_EQ(frames[0].discharge_time, a.discharge_time);
  EXPECT_EQ(frames[1].requested_time, 2.0 / 3.0);
  EXPECT_TRUE(frames[0].complete);
  EXPECT_FALSE(frames[1].complete);

  const FieldsGrid g = read_fields_grid(path_);
  EXPECT_TRUE(bits_equal(g.r, a.r));
  EXPECT_TRUE(bits_equal(g.z, a.z));

  const StoredFieldFrame ra = read_field_frame(path_, "000000");
  EXPECT_EQ(ra.frame.nr, nr);
  EXPECT_EQ(ra.frame.nz, nz);
  EXPECT_EQ(ra.frame.time, a.time);
  for (auto m : {&FieldFrame::density, &FieldFrame::velocity, &FieldFrame::angular_velocity,
                 &FieldFrame::spin_supply, &FieldFrame::stress, &FieldFrame::stress_kinetic,
                 &FieldFrame::stress_contact, &FieldFrame::stress_wall, &FieldFrame::couple_stress,
                 &FieldFrame::couple_stress_kinetic, &FieldFrame::couple_stress_contact,
                 &FieldFrame::couple_stress_wall}) {
    EXPECT_TRUE(bits_equal(ra.frame.*m, a.*m));
  }
  EXPECT_TRUE(ra.frame.present.stress && ra.frame.present.couple_stress &&
              ra.frame.present.spin_supply && ra.frame.present.density);
  EXPECT_EQ(ra.attributes.kernel, "sb");
  EXPECT_EQ(ra.attributes.spatial_width, 2.0);
  EXPECT_EQ(ra.attributes.temporal_width, 0.5);
  EXPECT_EQ(ra.attributes.sample_interval, 0.1);
  EXPECT_EQ(ra.attributes.samples, 9);
  EXPECT_TRUE(ra.attributes.complete);

  // Only what is present is written, and read back as absent.
  const StoredFieldFrame rb = read_field_frame(path_, "000001");
  EXPECT_TRUE(bits_equal(rb.frame.velocity, b.velocity));
  EXPECT_TRUE(rb.frame.stress.empty());
  EXPECT_TRUE(rb.frame.couple_stress_wall.empty());
  EXPECT_FALSE(rb.frame.present.stress);
  EXPECT_FALSE(rb.frame.present.spin_supply);
  EXPECT_TRUE(rb.frame.present.velocity);
  EXPECT_FALSE(rb.attributes.complete);
}

TEST_F(FieldsH5, LayoutAsSpecReadByH5py) {
  // The system's python3 (python3-h5py), which a python3 earlier on PATH may hide.
  std::string python;
  for (const char* p : {"/usr/bin/python3", "python3"}) {
    if (std::system((std::string(p) + " -c 'import h5py' >/dev/null 2>&1").c_str()) == 0) {
      python = p;
      break;
    }
  }
  if (python.empty()) GTEST_SKIP() << "no python3 with h5py (apt-get install python3-h5py)";
  const std::size_t nr = 3, nz = 4;
  FieldsWriter w(path_, grid(nr, 0, 0.5), grid(nz, -1, 0.5), file_attributes());
  w.append(make_frame(1, nr, nz), frame_attributes(0.5, true));
  w.append(make_frame(2, nr, nz, false), frame_attributes(1.0, false));
  const fs::path script = dir_ / "check.py";
  std::ofstream(script) << R"(import sys, h5py, numpy as np
f = h5py.File(sys.argv[1], "r")
assert f["grid/r"].shape == (3,), f["grid/r"].shape
assert f["grid/z"].shape == (4,)
assert list(f["frames"].keys()) == ["000000", "000001"], list(f["frames"].keys())
a = f["frames/000000"]
for k in ["time", "discharge_time", "spatial_width", "temporal_width"]:
    assert np.isfinite(a.attrs[k]), k
assert a.attrs["kernel"] == "sb", repr(a.attrs["kernel"])
assert a.attrs["temporal_width"] == 0.5
assert a.attrs["complete"] == 1
assert a["density"].shape == (4, 3), a["density"].shape
for k in ["velocity", "angular_velocity", "spin_supply"]:
    assert a[k].shape == (4, 3, 3), (k, a[k].shape)
for k in ["stress", "stress_kinetic", "stress_contact", "stress_wall", "couple_stress",
          "couple_stress_kinetic", "couple_stress_contact", "couple_stress_wall"]:
    assert a[k].shape == (4, 3, 3, 3), (k, a[k].shape)
s = a["stress"][()]
assert np.allclose(s, a["stress_kinetic"][()] * 0 + s)
b = f["frames/000001"]
assert b.attrs["complete"] == 0
assert "stress" not in b and "density" in b
assert f.attrs["kernel"] == "sb"
print("ok")
)";
  const std::string out = (dir_ / "h5py.txt").string();
  const std::string cmd = python + " " + script.string() + " " + path_ + " >" + out + " 2>&1";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << test::slurp(out);
  EXPECT_EQ(test::slurp(out), "ok\n");
}

TEST_F(FieldsH5, ErrorsNameTheFile) {
  const std::size_t nr = 3, nz = 4;
  EXPECT_THROW(list_field_frames(path_), std::runtime_error);  // missing
  try {
    list_field_frames(path_);
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path_), std::string::npos) << e.what();
  }
  FieldsWriter w(path_, grid(nr, 0, 0.5), grid(nz, -1, 0.5), file_attributes());
  FieldFrame bad = make_frame(1, nr, nz);
  bad.stress.pop_back();
  try {
    w.append(bad, frame_attributes(0, true));
    ADD_FAILURE() << "a short stress array was written";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("stress"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path_), std::string::npos) << e.what();
  }
  FieldFrame other_grid = make_frame(1, nr + 1, nz);
  EXPECT_THROW(w.append(other_grid, frame_attributes(0, true)), std::runtime_error);
  FieldFrame missing = make_frame(1, nr, nz);
  missing.density.clear();  // present says it is there
  EXPECT_THROW(w.append(missing, frame_attributes(0, true)), std::runtime_error);
  EXPECT_EQ(list_field_frames(path_).size(), 0u);
  w.append(make_frame(1, nr, nz), frame_attributes(0, true));
  try {
    read_field_frame(path_, "000007");
    ADD_FAILURE() << "read a frame that is not there";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no frame 000007 (has 000000..000000)"), std::string::npos)
        << e.what();
  }
  // Not a fields file.
  const std::string other = (dir_ / "other.h5").string();
  H5::H5File(other, H5F_ACC_TRUNC).close();
  EXPECT_THROW(list_field_frames(other), std::runtime_error);
}

// A last frame that a killed writer left half written (a dataset its `fields` names is
// missing) is not listed, and reading it says so.
TEST_F(FieldsH5, IncompleteLastFrameIsLeftOut) {
  const std::size_t nr = 3, nz = 4;
  FieldsWriter w(path_, grid(nr, 0, 0.5), grid(nz, -1, 0.5), file_attributes());
  w.append(make_frame(1, nr, nz), frame_attributes(0, true));
  {
    H5::H5File f(path_, H5F_ACC_RDWR);
    H5::Group g = f.createGroup("/frames/000001");
    const double t = 1;
    for (const char* name : {"time", "discharge_time"}) {
      g.createAttribute(name, H5::PredType::IEEE_F64LE, H5::DataSpace(H5S_SCALAR))
          .write(H5::PredType::NATIVE_DOUBLE, &t);
    }
    H5::StrType st(H5::PredType::C_S1, H5T_VARIABLE);
    g.createAttribute("kernel", st, H5::DataSpace(H5S_SCALAR)).write(st, H5std_string("sb"));
    g.createAttribute("fields", st, H5::DataSpace(H5S_SCALAR))
        .write(st, H5std_string("density,velocity"));
    const long long one = 1;
    g.createAttribute("complete", H5::PredType::STD_I64LE, H5::DataSpace(H5S_SCALAR))
        .write(H5::PredType::NATIVE_LLONG, &one);
    const hsize_t dims[2] = {nz, nr};
    std::vector<double> zeros(nz * nr);
    g.createDataSet("density", H5::PredType::IEEE_F64LE, H5::DataSpace(2, dims))
        .write(zeros.data(), H5::PredType::NATIVE_DOUBLE);
  }
  ASSERT_EQ(list_field_frames(path_).size(), 1u);
  try {
    read_field_frame(path_, "000001");
    ADD_FAILURE() << "read an incomplete frame";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("incomplete"), std::string::npos) << e.what();
  }
}

// SIGKILL at random moments of a writer appending frames: every frame before the one being
// written stays readable.
TEST_F(FieldsH5, SurvivesSigkillDuringAppends) {
  const std::size_t nr = 21, nz = 41;  // about 0.3 MB per frame
  std::mt19937 rng(7);
  for (int trial = 0; trial < 6; ++trial) {
    const std::string path = (dir_ / ("killed" + std::to_string(trial) + ".h5")).string();
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      FieldsWriter w(path, grid(nr, 0, 0.5), grid(nz, -1, 0.5), file_attributes());
      for (int k = 0;; ++k) w.append(make_frame(k, nr, nz), frame_attributes(k, true));
    }
    // Let it write a few frames first (creating the file included).
    std::this_thread::sleep_for(std::chrono::milliseconds(40 + rng() % 60));
    kill(pid, SIGKILL);
    waitpid(pid, nullptr, 0);
    if (!fs::exists(path)) continue;  // killed before it was created (and renamed into place)
    const std::vector<FieldFrameInfo> frames = list_field_frames(path);
    for (const FieldFrameInfo& info : frames) {
      const StoredFieldFrame f = read_field_frame(path, info.key);
      const FieldFrame want = make_frame(std::stoi(info.key), nr, nz);
      EXPECT_TRUE(bits_equal(f.frame.stress, want.stress)) << info.key;
    }
  }
}

}  // namespace
}  // namespace hopper
