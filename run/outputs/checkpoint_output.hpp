// checkpoint.h5 (io/checkpoint_h5.hpp): what `hopper resume` continues from, written every
// output.checkpoint_interval of simulation time (by default the snapshot interval) after the
// step's other outputs, and when the run is stopped. Its content comes from the run (the
// simulation's state, the stages, the wall time so far) and from every output's save().
#pragma once

#include <functional>
#include <string>

#include "io/checkpoint_h5.hpp"
#include "run/outputs/output.hpp"

namespace hopper {

class CheckpointOutput : public Output {
 public:
  // collect: the checkpoint of the run as it is now (it calls save() of every output, this one
  // included). from: a checkpoint to continue from, or nullptr.
  CheckpointOutput(std::string path, double interval, std::function<Checkpoint()> collect,
                   const Checkpoint* from);
  void step(StepContext& ctx) override;
  void finish(bool stopped, const std::function<void()>& publish) override;
  void status(RunStatus& st) const override;
  void save(Checkpoint& c) const override;
  // No checkpoint at the stop: the run is being deleted, or its disk is full.
  void skip_final() { skip_final_ = true; }

 private:
  void write();

  std::string path_;
  Trigger every_;
  std::function<Checkpoint()> collect_;
  int written_ = 0;
  double seconds_ = 0;  // wall time spent writing checkpoints in this process [s]
  double last_time_ = -1;  // simulation time of the last one written [sqrt(d/g)]
  std::int64_t last_step_ = -1;
  std::int64_t last_bytes_ = 0;
  bool skip_final_ = false;
};

}  // namespace hopper
