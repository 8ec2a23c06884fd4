// The bundled small hopper (diameter 10, orifice 4, 2,500 spheres) end to end: fill, settle,
// discharge. Checks the discharge rate against Beverloo's law, that the walls carry the settled
// bed, that nothing leaves through the walls, and that the flow zones of the paper appear.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <string>
#include <vector>

#include "run/run.hpp"
#include "run/replay.hpp"
#include "io/run_files.hpp"
#include "io/scene_json.hpp"
#include "io/snapshot_h5.hpp"
#include "sim/vec.hpp"
#include "tests/support/series_csv.hpp"
#include "tests/support/temp_dir.hpp"

namespace hopper::test {
namespace {

class SmallHopper : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    temp_ = new TempDir("hopper_small");
    dir_ = temp_->path().string();
    // The bundled scene, run until well past 60% discharged.
    LoadedScene s = load_scene_file(std::string(HOPPER_SOURCE_DIR) + "/scenes/hopper-small.json",
                                    {"stages.2.min_duration=200", "stages.2.max_duration=230",
                                     "output.snapshot_interval=10", "output.contacts=false"});
    scene_ = new LoadedScene(s);
    RunOptions opt;
    opt.out_dir = dir_;
    opt.threads = 2;
    status_ = new RunStatus(run_scene(*scene_, opt));
  }
  static void TearDownTestSuite() {
    delete temp_;
    delete scene_;
    delete status_;
  }
  static TempDir* temp_;
  static std::string dir_;
  static LoadedScene* scene_;
  static RunStatus* status_;
};
TempDir* SmallHopper::temp_ = nullptr;
std::string SmallHopper::dir_;
LoadedScene* SmallHopper::scene_ = nullptr;
RunStatus* SmallHopper::status_ = nullptr;

// Beverloo: W = C rho_b sqrt(g) (D0 - k d)^(5/2), C = 0.58, k = 1.5, rho_b the measured bulk
// density, d the mean diameter; the steady rate is the slope of the discharged mass over the
// 10-60% window. Within 20%.
TEST_F(SmallHopper, DischargeRateWithinTwentyPercentOfBeverloo) {
  ASSERT_EQ(status_->state, RunState::Finished) << status_->error;
  const auto& packing = status_->extra["packing"];
  const double rho_b = packing["bulk_density"].get<double>();
  ASSERT_GT(rho_b, 0.5);
  const std::vector<std::vector<double>> rows = numeric_rows(read_series_csv(dir_ + "/series.csv"));
  const double n0 = 2500;
  // Mean particle mass from the fill's size distribution, uniform in 0.8-1.0: E[d^3].
  const double mean_mass = (1.0 - std::pow(0.8, 4)) / (4 * 0.2);
  std::vector<double> tt, dd;
  for (const auto& r : rows) {
    const double discharged = r[3];
    if (discharged >= 0.1 * n0 && discharged <= 0.6 * n0) {
      tt.push_back(r[0]);
      dd.push_back(discharged);
    }
  }
  ASSERT_GT(tt.size(), 50u) << "never reached 60% discharged";
  double mt = 0, md = 0;
  for (std::size_t k = 0; k < tt.size(); ++k) {
    mt += tt[k];
    md += dd[k];
  }
  mt /= static_cast<double>(tt.size());
  md /= static_cast<double>(tt.size());
  double sxy = 0, sxx = 0;
  for (std::size_t k = 0; k < tt.size(); ++k) {
    sxy += (tt[k] - mt) * (dd[k] - md);
    sxx += (tt[k] - mt) * (tt[k] - mt);
  }
  const double rate = sxy / sxx;  // particles per time unit
  const double d = 0.9, d0 = 4.0;
  const double beverloo = 0.58 * rho_b * std::pow(d0 - 1.5 * d, 2.5) / mean_mass;
  std::cout << "[ measured ] discharge rate " << rate << " particles/time, Beverloo " << beverloo
            << " (rho_b " << rho_b << "), ratio " << rate / beverloo << "\n";
  EXPECT_NEAR(rate, beverloo, 0.2 * beverloo);
}

// The settled bed: the walls carry its weight (series.csv's wall_force_z at the end of the
// settle stage) within 1% (the settle stage ends at a small, not zero, kinetic energy).
TEST_F(SmallHopper, SettledBedIsCarriedByTheWalls) {
  const std::vector<std::vector<double>> rows = numeric_rows(read_series_csv(dir_ + "/series.csv"));
  double weight = 0;
  // The last row of the settle stage (stage index 1).
  const std::vector<double>* last_settle = nullptr;
  for (const auto& r : rows)
    if (r[1] == 1) last_settle = &r;
  ASSERT_NE(last_settle, nullptr);
  const Snapshot first = read_snapshot(dir_ + "/snapshots.h5", "000000");
  for (double r : first.radius) weight += 8.0 * r * r * r;  // m = d^3 with density 6/pi
  EXPECT_NEAR((*last_settle)[7], -weight, 0.01 * weight);
}

// Nothing leaves through the cylinder or the plate: at every snapshot, every particle above the
// bottom is inside the cylinder (surface within 0.05 d, the largest overlap), and every one
// below it is under the orifice.
TEST_F(SmallHopper, NothingEscapesThroughTheWalls) {
  const std::string h5 = dir_ + "/snapshots.h5";
  const auto list = list_snapshots(h5);
  ASSERT_GT(list.size(), 10u);
  const double radius = 5.0, orifice = 2.0;
  for (const SnapshotInfo& info : list) {
    const Snapshot s = read_snapshot(h5, info.key);
    for (std::size_t k = 0; k < s.id.size(); ++k) {
      const Vec3& x = s.position[k];
      const double rho = std::hypot(x.x(), x.y());
      if (x.z() >= 0) {
        ASSERT_LE(rho + s.radius[k], radius + 0.05) << "snapshot " << info.key << " id " << s.id[k];
      } else {
        ASSERT_LE(rho, orifice + 1.0) << "snapshot " << info.key << " id " << s.id[k]
                                      << " below the plate outside the orifice";
      }
    }
  }
}

// The paper's flow zones during discharge: particles in the bottom corner barely move (the
// stagnant zone) while those above the orifice fall fast: mean speeds differ by 10x or more.
TEST_F(SmallHopper, StagnantCornerAndFastCoreDuringDischarge) {
  const std::string h5 = dir_ + "/snapshots.h5";
  int checked = 0;
  for (const SnapshotInfo& info : list_snapshots(h5)) {
    if (info.discharge_time < 20 || info.discharge_time > 100) continue;
    const Snapshot s = read_snapshot(h5, info.key);
    double corner = 0, core = 0;
    int n_corner = 0, n_core = 0;
    for (std::size_t k = 0; k < s.id.size(); ++k) {
      const Vec3& x = s.position[k];
      const double rho = std::hypot(x.x(), x.y());
      const double speed = s.velocity[k].norm();
      if (rho > 3.0 && x.z() > 0 && x.z() < 1.5) {
        corner += speed;
        ++n_corner;
      } else if (rho < 1.0 && x.z() > 0 && x.z() < 3.0) {
        core += speed;
        ++n_core;
      }
    }
    ASSERT_GT(n_corner, 10);
    ASSERT_GT(n_core, 3);
    corner /= n_corner;
    core /= n_core;
    std::cout << "[ measured ] t_d = " << info.discharge_time << ": corner mean speed " << corner
              << ", core " << core << "\n";
    EXPECT_LT(corner, 0.1 * core);
    ++checked;
  }
  EXPECT_GT(checked, 3);
}

}  // namespace
}  // namespace hopper::test
