// series.csv (SPEC.md): a row every output.series_interval of simulation time, at every
// snapshot (a row at least every snapshot interval), at the start, at every stage change and
// at the last step.
#pragma once

#include <string>

#include "io/run_files.hpp"
#include "run/outputs/output.hpp"
#include "scene/scene.hpp"

namespace hopper {

class SeriesOutput : public Output {
 public:
  // from: a checkpoint to continue from (the file is cut back to its rows), or nullptr.
  SeriesOutput(const std::string& path, const OutputDef& output, const Checkpoint* from);
  void step(StepContext& ctx) override;
  void save(Checkpoint& c) const override;

 private:
  SeriesWriter writer_;
  Trigger every_, at_snapshots_;
};

}  // namespace hopper
