// Reading a scene from JSON (SPEC.md, "Scene (JSON)" and "Command line"): type and range checks,
// defaults, the hopper shorthand, the particle source and the effect choice.
//
// Every error is a SceneError naming the key path ("stages.1.duration",
// "particles.list.3.diameter"), the reason and the offending value, so that `hopper run` / `hopper
// validate` can print it as it is and exit 2. Unknown keys are errors at every level. A key whose
// value is JSON null counts as absent (its default applies), so `--set hopper=null` drops a
// preset's hopper.
//
// Defaults are those of sim/scene.hpp. Choices this file makes where the spec is silent:
// - walls[*].friction defaults to 0.5 (the hopper's wall_friction default), with or without a
// hopper.
// - hopper.orifice_diameter defaults to 0 (a closed bottom); hopper.diameter is required.
// - hopper.height, when absent, is the height the fill needs plus 5 (see fill_height in the .cpp),
//   or for a list/file source the highest particle centre plus 5.
// - a stage is either timed (duration) or conditional (until + max_duration), never both.
// - stage names default to "stage<N>", N its index in `stages` (0-based, as in key paths).
// - particles.file is resolved against base_dir to an absolute path, and that path is what
//   Scene::particles.file and the resolved JSON hold, so the resolved scene reads the same
//   particles from any directory (e.g. a run directory's scene.json).
// - particles.snapshot defaults to "last" and is refused for a text file.
#pragma once

#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "scene/failure.hpp"
#include "scene/scene.hpp"

namespace hopper {

// An invalid scene. what() is "<key_path>: <reason>", e.g.
// "material.poisson_ratio: must be in (-1, 0.5), got 0.7"; just the reason when the error is not
// about one key (a scene file that cannot be read or is not JSON).
struct SceneError : Failure {
  SceneError(std::string path, std::string why);

  std::string key_path;  // dotted, array indices as numbers: "stages.1.duration"; may be ""
  std::string reason;    // "must be > 0, got -1"
};

struct LoadedScene {
  // The scene, every section of it, resolved: defaults filled in, the hopper shorthand expanded
  // into scene.walls, file particles read into scene.particles.list, effects resolved. What the
  // rest of the program reads.
  Scene scene;
  // The same scene as JSON with every default filled in and "effects" holding the six resolved
  // booleans: what scene.json and `hopper validate` print. It keeps the hopper shorthand (its
  // walls are not repeated in "walls"), the particle file name (not the particles read) and
  // lists as given, so parse_scene(resolved) gives the same Scene and the same resolved JSON.
  nlohmann::json resolved;
};

struct ParseOptions {
  // false: a particles.file is named but not read (scene.particles.list stays empty), for
  // reading a run's scene.json for its settings alone; such a scene must not be simulated.
  bool read_particle_files = true;
};

// Parses and validates a scene. base_dir resolves a relative particles.file path ("" = the
// current directory). Throws SceneError.
LoadedScene parse_scene(const nlohmann::json& j, const std::string& base_dir,
                        const ParseOptions& options = {});

// RUN_DIR/scene.json (a resolved scene) for its settings, without reading particle files.
// Throws SceneError naming the file when it is missing or not a valid scene.
Scene read_run_scene(const std::string& run_dir);

// Reads a scene file, applies each "--set" assignment in order (see apply_set), then parses it
// with the file's directory as base_dir. An unreadable file or a JSON syntax error is a SceneError
// naming the file (and the line and column for syntax errors).
LoadedScene load_scene_file(const std::string& path, const std::vector<std::string>& sets);

// Applies one "KEY.PATH=VALUE" assignment to a scene's JSON. VALUE is parsed as JSON
// (`time_step=0.0005`, `hopper.diameter=10`, `name="x"`, `stages=[{"duration": 5}]`); text that
// is not JSON is taken as a string (`name=x`). A path step that is a number indexes an array
// (`stages.1.duration=30`) and must be in range. Missing intermediate objects are created; a
// missing array is not. Throws SceneError naming the path; on error j is left unchanged.
void apply_set(nlohmann::json& j, const std::string& assignment);
// The value of an assignment as apply_set reads it: JSON when it parses, else the text as a
// string. Throws SceneError for a number beyond the range of a double.
nlohmann::json parse_set_value(const std::string& text);

// A text particle file: one particle per line, columns x y z diameter separated by whitespace or
// commas; '#' starts a comment; the first non-comment line may be a header (anything that does not
// parse as numbers). Throws std::runtime_error "<path>:<line>: <reason>".
std::vector<ParticleInit> read_particle_text_file(const std::string& path);

}  // namespace hopper
