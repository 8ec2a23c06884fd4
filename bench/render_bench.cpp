// hopper_render_bench: how long each image kind takes on the paper's hopper (24,000 settled
// spheres) at the scene's image size (1024 x 768), the drawing alone (the input is made
// untimed). Prints one JSON line; with --out, keeps the images there.
//
//   hopper_render_bench [--scene scenes/hopper-paper.json] [--settled bench/data/settled-paper.h5]
//                       [--steps 300] [--repeat 3] [--out DIR]
//
// The input: the settled packing, the orifice opened and `--steps` steps run (so that the bed
// moves and has contacts), one snapshot with contacts, and one fields frame of it (averaging
// settings of the scene, one instant).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <string>
#include <vector>

#include "analysis/fields.hpp"
#include "io/scene_json.hpp"
#include "render/images.hpp"
#include "render/osmesa_context.hpp"
#include "render/run_renders.hpp"
#include "render/vtu_files.hpp"
#include "sim/simulation.hpp"

namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  using namespace hopper;
  using clock = std::chrono::steady_clock;
  std::map<std::string, std::string> a = {{"scene", "scenes/hopper-paper.json"},
                                          {"settled", "bench/data/settled-paper.h5"},
                                          {"steps", "300"},
                                          {"repeat", "3"},
                                          {"out", ""}};
  for (int k = 1; k + 1 < argc; k += 2) {
    std::string key = argv[k];
    if (key.rfind("--", 0) != 0 || !a.count(key.substr(2))) {
      std::cerr << "usage: hopper_render_bench [--scene S] [--settled F] [--steps N] [--repeat R] "
                   "[--out DIR]\n";
      return 2;
    }
    a[key.substr(2)] = argv[k + 1];
  }
  const LoadedScene scene =
      load_scene_file(a["scene"], {"particles={\"file\": \"" +
                                   std::filesystem::absolute(a["settled"]).string() + "\"}",
                                   "stages=[{\"open_orifice\": true, \"duration\": 1}]"});
  Simulation sim(scene.scene, 2);
  sim.open_orifice();
  const int steps = std::stoi(a["steps"]);
  for (int k = 0; k < steps; ++k) sim.step();
  Snapshot snap = sim.snapshot(true);
  AveragingSettings avg = scene.scene.averaging;
  avg.temporal_width = 0;
  const auto f0 = clock::now();
  FieldFrame frame = compute_frame({{std::make_shared<const Snapshot>(snap), 1.0}}, avg,
                                   scene.scene.material.density, snap.time, snap.discharge_time);
  const double frame_s = std::chrono::duration<double>(clock::now() - f0).count();

  RenderSettings settings = render_settings(scene.scene);
  const int repeat = std::max(1, std::stoi(a["repeat"]));
  nlohmann::json out;
  out["particles"] = snap.id.size();
  out["section_particles"] = central_section(snap).size();
  out["contacts"] = snap.contacts.size();
  out["width"] = settings.image.width;
  out["height"] = settings.image.height;
  out["renderer"] = offscreen_renderer();
  out["fields_frame_s"] = frame_s;
  const std::string dir = a["out"].empty() ? std::filesystem::temp_directory_path().string() +
                                                 "/hopper_render_bench"
                                           : a["out"];
  std::filesystem::create_directories(dir);
  for (const std::string& kind : image_kinds()) {
    std::vector<double> runs;
    for (int r = 0; r < repeat; ++r) {
      const auto t0 = clock::now();
      if (is_particle_kind(kind)) {
        render_snapshot_kind(dir, kind, snap, settings);
      } else if (is_field_kind(kind)) {
        render_field_kind(dir, kind, frame, settings);
      } else {
        render_weighting_kind(dir, snap.discharge_time, settings);
      }
      runs.push_back(std::chrono::duration<double>(clock::now() - t0).count());
    }
    out["image_s"][kind] = median(runs);
  }
  const auto timed = [&](const char* name, auto write) {
    std::vector<double> runs;
    for (int r = 0; r < repeat; ++r) {
      const auto t0 = clock::now();
      write();
      runs.push_back(std::chrono::duration<double>(clock::now() - t0).count());
    }
    out["vtu_s"][name] = median(runs);
  };
  timed("particles", [&] { write_particles_vtu(snap, dir + "/particles_bench.vtu"); });
  timed("contacts", [&] { write_contacts_vtu(snap, dir + "/contacts_bench.vtu"); });
  timed("fields", [&] { write_fields_vtu(frame, dir + "/fields_bench.vtu"); });
  out["repeat"] = repeat;
  out["out"] = dir;
  std::cout << out.dump() << "\n";
  return 0;
}
