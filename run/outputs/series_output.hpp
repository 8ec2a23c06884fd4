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
  SeriesOutput(const std::string& path, const OutputDef& output);
  void step(StepContext& ctx) override;

 private:
  SeriesWriter writer_;
  Trigger every_, at_snapshots_;
};

}  // namespace hopper
