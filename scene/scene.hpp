// The scene: a plain value that fully describes one run (SPEC.md, "Scene (JSON)"), every
// section of it, with its defaults here (STYLE.md 12). io/scene_json.* alone reads it from JSON:
// it checks every key, fills the defaults below (and the few derived from other sections, which
// it documents), and everything else reads these fields.
//
// Units are the paper's dimensionless ones: length in d (the largest particle diameter), time in
// sqrt(d/g), mass in rho_p*pi*d^3/6 (a diameter-1 sphere of density 6/pi has mass 1), stress in
// pi*rho_p*d*g/6. Every field below states its unit in those terms.
//
// Header-only and free of dependencies beyond the standard library, so that every layer can
// take it: sim/ the simulation part, analysis/ the averaging section, render/ the render section.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "scene/averaging.hpp"
#include "scene/render.hpp"

namespace hopper {

using Vec3Array = std::array<double, 3>;

// The normal contact force (material.normal_model): the paper's Hertz law (eq. 3-4), or a
// linear spring-dashpot. Names as in the scene: kNormalModelNames[static_cast<int>(model)].
enum class NormalModel { Hertz, Hooke };
inline constexpr std::array<std::string_view, 2> kNormalModelNames = {"hertz", "hooke"};

struct MaterialDef {
  NormalModel normal_model = NormalModel::Hertz;
  double density = 6.0 / 3.14159265358979323846;  // rho_p [mass / d^3]
  double youngs_modulus = 50000.0;                // E [stress]
  double poisson_ratio = 0.3;                     // nu [-], in (-1, 0.5)
  double friction = 0.6;                          // mu, particle-particle [-]
  double rolling_friction = 0.001;                // mu_r of eq. 8, a length [d]
  // mu_r' of eq. 8: the viscous branch of the rolling torque, torque per relative angular
  // velocity [m d^2 / sqrt(d/g)]. The paper gives no value. 1.0 makes the torque viscous only
  // below |omega| = mu_r |f_n| / mu_r' (about 1e-3 rad per time unit under unit load), which
  // stops the sign chatter of a pure Coulomb torque at rest, and relaxes the spin of the
  // smallest sphere (I = 0.033) in 0.033 time units: stable for any dt below 0.06.
  double rolling_stiffness = 1.0;
  double normal_damping = 0.3;      // c_n of eq. 4 [-]
  double tangential_damping = 0.3;  // c_t of eq. 6 [-]
  // k_n of the linear model (normal_model "hooke") [m g / d]: by default the stiffness whose
  // impact of two unit spheres at sqrt(g d) lasts as long as Hertz's (sim/contact/hooke_normal.hpp,
  // 2135 for the paper's material). Not used, and 0, with hertz.
  double normal_stiffness = 0;

  bool operator==(const MaterialDef&) const = default;
};

enum class WallType { Plane, Cylinder, Bottom };

struct WallDef {
  WallType type = WallType::Plane;
  double friction = 0.5;               // mu against particles [-]
  Vec3Array point{0, 0, 0};            // plane: a point on it [d]
  Vec3Array normal{0, 0, 1};           // plane: unit normal towards the particles [-]
  double radius = 0;                   // cylinder: radius [d] (particles inside)
  double z_min = 0, z_max = 0;         // cylinder: axial extent [d]
  double z = 0;                        // bottom: height of the plate [d]
  double orifice_radius = 0;           // bottom: radius of the central hole [d]; 0 = none

  bool operator==(const WallDef&) const = default;
};

struct HopperDef {
  double diameter = 0;          // D [d]
  double orifice_diameter = 0;  // D0 [d]
  double height = 0;            // of the cylinder wall above the bottom [d]
  double wall_friction = 0.5;   // mu_w [-]

  bool operator==(const HopperDef&) const = default;
};

struct ParticleInit {
  Vec3Array position{0, 0, 0};          // [d]
  double diameter = 1;                  // [d]
  Vec3Array velocity{0, 0, 0};          // [sqrt(g d)]
  Vec3Array angular_velocity{0, 0, 0};  // [1 / sqrt(d/g)]
  // The particle's id; -1: numbered by its place in the list. A snapshot's particles keep
  // their ids, so a run continued from it names them as the run it came from did.
  std::int64_t id = -1;

  bool operator==(const ParticleInit&) const = default;
};

enum class SourceKind { Fill, List, File };

struct FillDef {
  std::int64_t count = 0;
  double diameter_min = 0.8;  // [d]
  double diameter_max = 1.0;  // [d]
  double initial_speed = 0;   // largest initial speed [sqrt(g d)]
  // Volume fraction of the loose random packing the fill inserts into (the region's height
  // follows from it); random sequential insertion jams near 0.38.
  double volume_fraction = 0.3;

  bool operator==(const FillDef&) const = default;
};

struct ParticleSource {
  SourceKind kind = SourceKind::Fill;
  FillDef fill;
  std::vector<ParticleInit> list;  // kind == List; also holds what a File source read
  std::string file;                // kind == File: path as given
  std::string snapshot;            // kind == File and an .h5 file: which snapshot ("" = last)
  // The list is a physical state (read from a snapshot): continued exactly as it is, overlaps
  // included. Otherwise the overlaps of a list or file are released gradually.
  bool physical_state = false;

  bool operator==(const ParticleSource&) const = default;
};

struct StageDef {
  std::string name;
  bool open_orifice = false;
  std::optional<double> duration;              // [sqrt(d/g)]
  std::optional<double> kinetic_energy_below;  // per particle [m g d]
  std::optional<double> max_duration;          // [sqrt(d/g)]
  // With `until`: the condition is not checked before this (a discharge starts at rest) [sqrt(d/g)]
  std::optional<double> min_duration;

  bool operator==(const StageDef&) const = default;
};

struct OutputDef {
  double snapshot_interval = 1.0;  // [sqrt(d/g)]; 0 = no snapshots
  bool contacts = false;           // store contact lists with snapshots
  double series_interval = 0.1;    // rows of series.csv [sqrt(d/g)]
  // Between the checkpoints a run keeps to be resumed exactly (checkpoint.h5) [sqrt(d/g)]; by
  // default the snapshot interval, or 10 when no snapshots are stored.
  double checkpoint_interval = 10.0;

  bool operator==(const OutputDef&) const = default;
};

// Which terms of the model are simulated. Resolved once from the scene (an effect that the
// parameters make vanish is off) and then from the `effects` overrides; the contact loops are
// instantiated for exactly this set.
struct EffectsDef {
  bool friction = true;            // tangential force and its history (eq. 5)
  bool normal_damping = true;      // eq. 4
  bool tangential_damping = true;  // eq. 6
  bool rolling_friction = true;    // eq. 8
  bool gravity = true;
  bool walls = true;

  bool operator==(const EffectsDef&) const = default;
};

struct Scene {
  std::string name = "scene";
  std::string description;  // free text, shown with the presets
  std::uint64_t seed = 1;
  double time_step = 0.001;  // [sqrt(d/g)]
  Vec3Array gravity{0, 0, -1};  // [g]
  MaterialDef material;
  std::optional<HopperDef> hopper;
  std::vector<WallDef> walls;  // the resolved list: the hopper shorthand expands into it
  ParticleSource particles;
  double removal_z = -5;  // [d]
  std::vector<StageDef> stages;
  OutputDef output;
  AveragingSettings averaging;  // no times: no averaging
  RenderDef render;             // no times: nothing drawn during the run
  EffectsDef effects;
  std::string preset;  // name of the bundled scene it came from, if any

  bool operator==(const Scene&) const = default;
};

// Whether a stage after the first opens the orifice: the discharge clock then starts at that
// opening, and discharge times (averaging.times, render.times) count from there.
inline bool opens_later(const Scene& s) {
  for (std::size_t k = 0; k < s.stages.size(); ++k) {
    if (s.stages[k].open_orifice) return k > 0;
  }
  return false;
}

}  // namespace hopper
