#include "run/outputs/checkpoint_output.hpp"

#include <chrono>
#include <filesystem>

namespace hopper {

CheckpointOutput::CheckpointOutput(std::string path, double interval,
                                   std::function<Checkpoint()> collect, const Checkpoint* from)
    : path_(std::move(path)),
      every_(Trigger::every(interval, Clock::Simulation)),
      collect_(std::move(collect)) {
  if (from) {
    every_.set_position(from->integer("checkpoint.every"));
    last_time_ = from->sim.time;
    last_step_ = from->sim.steps;
  }
}

void CheckpointOutput::write() {
  const auto t0 = std::chrono::steady_clock::now();
  const Checkpoint c = collect_();
  write_checkpoint(path_, c);
  seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ++written_;
  last_time_ = c.sim.time;
  last_step_ = c.sim.steps;
  std::error_code ec;
  last_bytes_ = static_cast<std::int64_t>(std::filesystem::file_size(path_, ec));
}

void CheckpointOutput::step(StepContext& ctx) {
  // The state at the start is the scene itself: nothing to continue from yet.
  if (every_.due(ctx.clock) && !ctx.start) write();
}

// A stopped run is continued from where it stopped.
void CheckpointOutput::finish(bool stopped, const std::function<void()>&) {
  if (stopped && !skip_final_) write();
}

void CheckpointOutput::save(Checkpoint& c) const {
  c.integers["checkpoint.every"] = every_.position();
}

void CheckpointOutput::status(RunStatus& st) const {
  if (last_step_ < 0) return;
  st.extra["checkpoint"] = {{"time", last_time_},
                            {"step", last_step_},
                            {"written", written_},
                            {"write_seconds", seconds_},
                            {"bytes", last_bytes_}};
}

}  // namespace hopper
