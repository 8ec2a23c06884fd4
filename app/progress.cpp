#include "app/progress.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>

namespace hopper {

ProgressReporter::ProgressReporter() : tty_(isatty(STDERR_FILENO) != 0) {}

void ProgressReporter::update(double progress, const std::string& stage, double time,
                              long long particles, long long discharged, double rate) {
  const int percent = static_cast<int>(std::floor(progress * 100.0));
  if (tty_) {
    const int width = 30;
    const int filled = static_cast<int>(progress * width);
    std::fprintf(stderr, "\r[%.*s%*s] %3d%%  %-10s t=%9.3f  particles %lld  discharged %lld  %.2fM p-steps/s ",
                 filled, "##############################", width - filled, "", percent,
                 stage.c_str(), time, particles, discharged, rate / 1e6);
    std::fflush(stderr);
    drawn_ = true;
  } else if (percent > last_percent_) {
    std::fprintf(stderr, "progress %3d%%  stage %s  t=%.3f  particles %lld  discharged %lld  %.2fM p-steps/s\n",
                 percent, stage.c_str(), time, particles, discharged, rate / 1e6);
    std::fflush(stderr);
  }
  last_percent_ = std::max(last_percent_, percent);
}

void ProgressReporter::note(const std::string& line) {
  if (tty_ && drawn_) std::fprintf(stderr, "\n");
  std::fprintf(stderr, "%s\n", line.c_str());
  drawn_ = false;
}

void ProgressReporter::finish() {
  if (tty_ && drawn_) std::fprintf(stderr, "\n");
}

}  // namespace hopper
