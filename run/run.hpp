// One run of a scene into a run directory (SPEC.md "A run directory"), as `hopper run` and the
// service do it: the simulation thread steps the stages (run/stage_runner.hpp); after every
// step the run's outputs (run/outputs/: series rows, snapshots, images, averaging samples, the
// packing report) look at the step and write what their triggers (run/schedule.hpp) say is due.
// The averaging and the drawing have threads of their own (analysis/averager.hpp,
// run/render_queue.hpp). Writing output only reads the simulation.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>

#include "io/run_files.hpp"
#include "io/scene_json.hpp"
#include "run/disk_budget.hpp"
#include "sim/snapshot.hpp"

namespace hopper {

struct RunOptions {
  std::string out_dir;
  int threads = 0;  // 0 = all cores
  // Called with the live status at least every `status_period` wall seconds and at the end.
  std::function<void(const RunStatus&)> on_status;
  double status_period = 0.5;
  // Set to stop early (state stopped). Whatever the run is doing, it ends within about a
  // second: the loop checks it between steps, the averaging thread cancels the frame it is
  // computing, the render thread drops what is queued and ends after the image it draws.
  const std::atomic<bool>* stop = nullptr;
  // Set with `stop` when the run's files are about to be removed (a delete): no checkpoint is
  // written at the stop, nothing more is drawn or averaged.
  const std::atomic<bool>* discard = nullptr;
  // The run directory's budget and the free space its disk must keep (run/disk_budget.hpp),
  // looked at every disk_check_period wall seconds; past either the run fails (input/output)
  // with a message saying which, and writes no final checkpoint.
  DiskLimits disk;
  double disk_check_period = 0.25;
  // While set, the simulation waits between steps (state paused; status.json and on_status
  // still updated every status_period); cleared, it goes on from the same step. Stopping a
  // paused run works.
  const std::atomic<bool>* pause = nullptr;
  // The averaging thread (when averaging.times or averaging.every ask for frames): samples the queue holds before
  // the simulation waits for it, and a test hook called there with each sample.
  std::size_t averaging_queue = 4;
  std::function<void(const Snapshot&)> averaging_hook;
};

// Runs to the end; returns the final status (state finished, failed or stopped; a failure of
// any layer during the run is state failed with its kind and message). Throws a Failure
// (SceneError, SourceError: invalid input; IoError: the run directory cannot be made) for a run
// that cannot be set up, before anything is written but scene.json.
RunStatus run_scene(const LoadedScene& scene, const RunOptions& options);

// `hopper resume`: continues the run in options.out_dir from its checkpoint.h5 (stopped,
// killed, interrupted by a service stop or a power cut), to the same result to the bit as the
// run never interrupted: series.csv, snapshots.h5 and fields.h5 are cut back to the checkpoint
// and continued, images and VTK files not yet drawn then are drawn. Any thread count. Throws
// IoError (no checkpoint, unreadable files) or a Failure of kind invalid input (scene.json
// changed since) before anything is changed.
RunStatus resume_run(const RunOptions& options);

// RUN_DIR/checkpoint.h5: what resume_run continues from.
std::string checkpoint_path(const std::string& run_dir);

int default_threads();

}  // namespace hopper
