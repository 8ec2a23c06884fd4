// Bitwise determinism (STYLE.md 9, Box2D's determinism test): the state after N steps is the
// same to the bit for any number of threads and from run to run, and reading the state for
// output (snapshots, contacts, energies) never changes it (the trap of LAMMPS PR 1631).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "io/scene_json.hpp"
#include "sim/simulation.hpp"

extern char** environ;

namespace hopper {
namespace {

// About 800 spheres of 0.8-1 d filled into a hopper of diameter 8 with an orifice of 3, the
// paper's full model (friction, rolling friction, both dampings, wall friction) and random
// initial velocities up to 1. Particles are removed 0.2 below the bottom, so that discharge
// and the removal path of the rebuild happen within the run.
Scene determinism_scene() {
  const nlohmann::json j = nlohmann::json::parse(R"({
    "name": "determinism",
    "seed": 12345,
    "hopper": {"diameter": 8, "orifice_diameter": 3, "height": 30},
    "particles": {"fill": {"count": 800, "initial_speed": 1.0, "volume_fraction": 0.4}},
    "removal_z": -0.2,
    "stages": [{"duration": 1}, {"open_orifice": true, "duration": 1}]
  })");
  return parse_scene(j, "").scene;
}

constexpr std::int64_t kSteps = 2000, kOpenAt = 1000;

// The state after kSteps, pinned: the same number on every machine, CPU (8, 4 or 2 SIMD lanes),
// build (native or HOPPER_NATIVE=OFF, with sanitizers or without) and thread count. A change
// of it is a change of results: say why in the commit that changes it. (The fill's random
// placement is our own generator, sim/sources.cpp, not the C++ library's distributions.)
constexpr std::uint64_t kPinnedHash = 0xeecbbee67ae9f555ull;

struct Outcome {
  std::uint64_t hash = 0;
  std::int64_t discharged = 0;
  std::size_t particles = 0;
  std::int64_t contacts = 0;
};

// Runs kSteps, opening the orifice part-way. With `read_outputs`, every 10 steps it takes what
// the writers take: a snapshot with contacts, the contact list, energies, wall forces.
Outcome run(int threads, bool read_outputs = false) {
  Simulation sim(determinism_scene(), threads);
  double sink = 0;  // keeps the reads from being optimised away
  for (std::int64_t k = 0; k < kSteps; ++k) {
    if (k == kOpenAt) sim.open_orifice();
    sim.step();
    if (read_outputs && k % 10 == 0) {
      const Snapshot s = sim.snapshot(true);
      const std::vector<ContactRecord> c = sim.contacts();
      const Energies e = sim.energies();
      sink += static_cast<double>(s.contacts.size() + c.size()) + e.total() +
              sim.wall_force().sum() + sim.kinetic_energy_per_particle() +
              static_cast<double>(sim.contact_count()) + static_cast<double>(sim.state_hash() & 1u);
    }
  }
  if (read_outputs) {
    EXPECT_TRUE(std::isfinite(sink));
  }
  Outcome o;
  o.hash = sim.state_hash();
  o.discharged = sim.discharged();
  o.particles = sim.particles().size();
  o.contacts = sim.contact_count();
  return o;
}

void describe(const char* what, const Outcome& o) {
  std::cout << "[ measured ] " << what << ": hash " << std::hex << o.hash << std::dec << ", "
            << o.particles << " particles, " << o.discharged << " discharged, " << o.contacts
            << " contacts\n";
}

// ctest runs this with GOMP_SPINCOUNT=10000 (tests/CMakeLists.txt), as the hopper binary
// runs itself: with libgomp's default spin, 2 threads on cores shared with other work ran this
// 10-30x slower than 1 thread. The wait policy changes how idle threads wait, never results.
TEST(Determinism, SameStateHashForOneAndTwoThreadsAndFromRunToRun) {
  const Outcome one = run(1);
  describe("1 thread", one);
  // The run must exercise what could break determinism: contacts and discharge.
  ASSERT_GT(one.contacts, 100);
  ASSERT_GT(one.discharged, 0);
  const Outcome two = run(2);
  describe("2 threads", two);
  const Outcome again = run(2);
  describe("2 threads again", again);
  EXPECT_EQ(one.hash, two.hash) << "1 and 2 threads differ";
  EXPECT_EQ(one.discharged, two.discharged);
  EXPECT_EQ(two.hash, again.hash) << "two runs with 2 threads differ";
  EXPECT_EQ(one.hash, kPinnedHash) << std::hex << "the pinned state changed: 0x" << one.hash
                                   << " instead of 0x" << kPinnedHash;
}

TEST(Determinism, ReadingOutputsEveryTenStepsDoesNotChangeTheState) {
  // One thread: the reads are serial, and the thread count is the other test's business.
  const Outcome quiet = run(1, false);
  const Outcome observed = run(1, true);
  describe("no outputs", quiet);
  describe("outputs every 10 steps", observed);
  EXPECT_EQ(quiet.hash, observed.hash);
  EXPECT_EQ(quiet.discharged, observed.discharged);
  EXPECT_EQ(quiet.contacts, observed.contacts);
}

}  // namespace
}  // namespace hopper
