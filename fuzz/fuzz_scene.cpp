// libFuzzer target: the scene parser (io/scene_json.hpp) on arbitrary JSON text and `--set`
// assignments, as `hopper run/validate SCENE.json --set KEY.PATH=VALUE` and POST /api/runs take
// them. Input: the scene's text, then optionally a NUL byte and one assignment per line.
//
// The contract checked: every input is either a scene or a SceneError (an invalid-input Failure) naming
// what is wrong. Any other exception escaping (a json type error, std::out_of_range, ...) is a
// finding, as are crashes, hangs, leaks and undefined behaviour (built with ASan + UBSan).
// A parsed scene is parsed again from its resolved JSON and must give the same resolved JSON
// (io/scene_json.hpp promises it).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "io/scene_json.hpp"
#include "scene/failure.hpp"

namespace {

std::vector<std::string> lines(const std::string& s) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start <= s.size() && out.size() < 16) {
    const std::size_t end = s.find('\n', start);
    const std::string line = s.substr(start, end == std::string::npos ? std::string::npos : end - start);
    if (!line.empty()) out.push_back(line);
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 64 * 1024) return 0;
  const std::string input(reinterpret_cast<const char*>(data), size);
  const std::size_t nul = input.find('\0');
  const std::string text = input.substr(0, nul);
  const std::vector<std::string> sets =
      nul == std::string::npos ? std::vector<std::string>() : lines(input.substr(nul + 1));

  nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return 0;  // not JSON: the readers report that before parse_scene
  hopper::ParseOptions options;
  options.read_particle_files = false;  // no file system access from the fuzzer
  try {
    for (const std::string& s : sets) hopper::apply_set(j, s);
    const hopper::LoadedScene a = hopper::parse_scene(j, "/nonexistent", options);
    const hopper::LoadedScene b = hopper::parse_scene(a.resolved, "/nonexistent", options);
    if (a.resolved != b.resolved) std::abort();  // the resolved scene is not a fixed point
  } catch (const hopper::Failure& f) {
    // SceneError and the other invalid-input failures: the answer to a bad scene.
    if (f.kind != hopper::FailureKind::InvalidInput) std::abort();
  }
  return 0;
}
