// Settle once, discharge many times: a scene whose particles.file is an earlier run's
// snapshots.h5 starts from that snapshot exactly, velocities and spins included.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "run/run.hpp"
#include "run/replay.hpp"
#include "io/scene_json.hpp"
#include "io/snapshot_h5.hpp"

namespace hopper {
namespace {

namespace fs = std::filesystem;

TEST(RestartFromSnapshot, SecondRunStartsFromTheChosenSnapshotExactly) {
  const fs::path dir = fs::temp_directory_path() / ("hopper_restart_" + std::to_string(getpid()));
  fs::remove_all(dir);
  nlohmann::json settle = {
      {"name", "settle"},
      {"hopper", {{"diameter", 6.0}, {"orifice_diameter", 2.5}, {"height", 20.0}}},
      {"particles", {{"fill", {{"count", 200}, {"initial_speed", 0.5}}}}},
      {"stages", {{{"name", "fill"}, {"duration", 3.0}}}},
      {"output", {{"snapshot_interval", 1.0}}}};
  RunOptions opt;
  opt.out_dir = (dir / "settle").string();
  opt.threads = 1;
  ASSERT_EQ(run_scene(parse_scene(settle, ""), opt).state, RunState::Finished);
  const std::string h5 = (dir / "settle" / "snapshots.h5").string();
  const Snapshot source = read_snapshot(h5, "000002");  // t = 2: still moving
  double speed = 0;
  for (const Vec3& v : source.velocity) speed = std::max(speed, v.norm());
  ASSERT_GT(speed, 0.01) << "the chosen state should still be moving";

  nlohmann::json discharge = settle;
  discharge["name"] = "discharge";
  discharge["particles"] = {{"file", h5}, {"snapshot", "000002"}};
  discharge["stages"] = {{{"name", "discharge"}, {"open_orifice", true}, {"duration", 1.0}}};
  opt.out_dir = (dir / "discharge").string();
  ASSERT_EQ(run_scene(parse_scene(discharge, ""), opt).state, RunState::Finished);
  const Snapshot start =
      read_snapshot((dir / "discharge" / "snapshots.h5").string(), "000000");
  ASSERT_EQ(start.id.size(), source.id.size());
  // The file holds the particles in storage order, not by id: a renumbering would be seen.
  std::size_t out_of_place = 0;
  for (std::size_t k = 0; k < source.id.size(); ++k) out_of_place += source.id[k] != static_cast<std::int64_t>(k);
  ASSERT_GT(out_of_place, source.id.size() / 2);
  // The particles keep the snapshot's ids (and so every file of the two runs names them alike).
  for (std::size_t k = 0; k < source.id.size(); ++k) {
    std::size_t q = 0;
    while (q < start.id.size() && start.id[q] != source.id[k]) ++q;
    ASSERT_LT(q, start.id.size()) << "id " << source.id[k] << " is not in the continued run";
    EXPECT_EQ(start.position[q], source.position[k]) << "id " << source.id[k];
    EXPECT_EQ(start.velocity[q], source.velocity[k]);
    EXPECT_EQ(start.angular_velocity[q], source.angular_velocity[k]);
    EXPECT_DOUBLE_EQ(start.radius[q], source.radius[k]);
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace hopper
