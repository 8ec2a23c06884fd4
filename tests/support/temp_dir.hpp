// A fresh directory under the system temp directory for one test (or suite), removed with it.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <string>
#include <system_error>

namespace hopper::test {

class TempDir {
 public:
  enum Keep { Never, IfTestFailed };

  // PREFIX_<pid>_<n>, with n counting the directories this process made; emptied first should a
  // dead process with the same pid have left one behind. With IfTestFailed it stays for a look
  // when the current test has failed.
  explicit TempDir(const std::string& prefix, Keep keep = Never) : keep_(keep) {
    static std::atomic<int> counter{0};
    path_ = std::filesystem::temp_directory_path() /
            (prefix + "_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    if (keep_ == IfTestFailed && ::testing::Test::HasFailure()) return;
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  Keep keep_;
};

}  // namespace hopper::test
