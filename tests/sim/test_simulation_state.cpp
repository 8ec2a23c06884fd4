// sim/simulation_state.hpp: a simulation continued from its state() is the simulation never
// interrupted, to the bit, for any thread count: through list rebuilds, wall contacts, the
// orifice's opening and particles leaving through it.
#include <gtest/gtest.h>

#include <cstring>

#include "run/stage_runner.hpp"
#include "sim/simulation.hpp"

namespace hopper {
namespace {

// A small hopper: 400 spheres filled, settling, then discharging through a 4 d orifice.
Scene small_hopper() {
  Scene s;
  s.name = "state";
  s.hopper = HopperDef{6, 4, 20, 0.5};
  WallDef cyl;
  cyl.type = WallType::Cylinder;
  cyl.radius = 3;
  cyl.z_max = 20;
  WallDef bottom;
  bottom.type = WallType::Bottom;
  bottom.orifice_radius = 2;
  s.walls = {cyl, bottom};
  s.particles.kind = SourceKind::Fill;
  s.particles.fill.count = 400;
  s.particles.fill.initial_speed = 0.5;
  StageDef fill;
  fill.name = "fill";
  fill.duration = 1.5;
  StageDef discharge;
  discharge.name = "discharge";
  discharge.open_orifice = true;
  discharge.duration = 30;
  s.stages = {fill, discharge};
  return s;
}

bool same_bits(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(Vec3)) == 0;
}

TEST(SimulationState, ContinuesToTheBitForAnyThreadCount) {
  const Scene scene = small_hopper();
  Simulation sim(scene, 1);
  StageRunner runner(sim, scene.stages);
  // Interrupt in the fill, right after the opening, and while particles leave.
  for (const std::int64_t at : {700, 1501, 6000}) {
    while (sim.step_count() < at) runner.step();
    const SimulationState st = sim.state();
    Simulation uninterrupted = sim;  // a copy goes on as if nothing happened
    for (int k = 0; k < 600; ++k) uninterrupted.step();
    for (const int threads : {1, 2}) {
      Simulation resumed(scene, st, threads);
      ASSERT_EQ(resumed.state_hash(), sim.state_hash()) << "restored at " << at;
      for (int k = 0; k < 600; ++k) resumed.step();  // several list builds
      ASSERT_EQ(resumed.state_hash(), uninterrupted.state_hash())
          << "from step " << at << ", " << threads << " threads";
      EXPECT_TRUE(same_bits(resumed.particles().f, uninterrupted.particles().f));
      EXPECT_TRUE(same_bits(resumed.particles().w, uninterrupted.particles().w));
      EXPECT_EQ(resumed.discharged(), uninterrupted.discharged());
      EXPECT_EQ(resumed.neighbor_list().builds, uninterrupted.neighbor_list().builds);
    }
  }
  EXPECT_GT(sim.discharged(), 0) << "the test must reach the discharge";
}

TEST(SimulationState, RefusesAStateOfAnotherShape) {
  const Scene scene = small_hopper();
  Simulation sim(scene, 1);
  SimulationState st = sim.state();
  st.wall_near.pop_back();
  EXPECT_THROW(Simulation(scene, st, 1), std::invalid_argument);
}

}  // namespace
}  // namespace hopper
