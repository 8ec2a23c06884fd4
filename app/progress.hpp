// Progress of a long run on stderr: a bar redrawn in place on a terminal, one line per percent
// otherwise (a log file or CI stays readable).
#pragma once

#include <string>

namespace hopper {

class ProgressReporter {
 public:
  ProgressReporter();
  void update(double progress, const std::string& stage, double time, long long particles,
              long long discharged, double rate);
  void finish();
  // A line of its own (the bar, if any, is redrawn after it).
  void note(const std::string& line);

 private:
  bool tty_;
  int last_percent_ = -1;
  bool drawn_ = false;
};

}  // namespace hopper
