// The hopper binary run as a child process: stdin from /dev/null, stdout and stderr into files.
#pragma once

#include <fcntl.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>

#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "tests/support/text_file.hpp"

extern char** environ;

namespace hopper::test {

struct Process {
  int exit_code = -1;  // -1 unless it exited
  int signal = 0;      // the signal that ended it, if one did
  std::string out, err;
};

// `hopper ARGS...` (HOPPER_BINARY) as exec wants it: argv points into strings.
struct HopperArgv {
  explicit HopperArgv(const std::vector<std::string>& args) : strings{HOPPER_BINARY} {
    strings.insert(strings.end(), args.begin(), args.end());
    for (std::string& a : strings) argv.push_back(a.data());
    argv.push_back(nullptr);
  }
  HopperArgv(const HopperArgv&) = delete;
  HopperArgv& operator=(const HopperArgv&) = delete;
  std::vector<std::string> strings;
  std::vector<char*> argv;
};

// Starts `hopper ARGS...` (HOPPER_BINARY) with stdout and stderr into DIR/stdout.txt and
// DIR/stderr.txt. Returns its pid, or -1 (and a test failure) when it cannot be started.
inline pid_t spawn_hopper(const std::vector<std::string>& args, const std::filesystem::path& dir) {
  HopperArgv command(args);
  std::vector<char*>& argv = command.argv;
  const std::string out = (dir / "stdout.txt").string(), err = (dir / "stderr.txt").string();
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&fa, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) {
    ADD_FAILURE() << "cannot start " << argv[0] << ": " << std::strerror(rc);
    return -1;
  }
  return pid;
}

// As spawn_hopper, with no file of the process allowed to grow past `max_file_bytes`
// (RLIMIT_FSIZE, SIGXFSZ ignored): a write past it fails with EFBIG as on a full disk.
inline pid_t spawn_hopper_file_limit(const std::vector<std::string>& args,
                                     const std::filesystem::path& dir, long long max_file_bytes) {
  HopperArgv command(args);
  std::vector<char*>& argv = command.argv;
  const std::string out = (dir / "stdout.txt").string(), err = (dir / "stderr.txt").string();
  const pid_t pid = fork();
  if (pid < 0) {
    ADD_FAILURE() << "fork: " << std::strerror(errno);
    return -1;
  }
  if (pid == 0) {  // only async-signal-safe calls from here
    const int in_fd = open("/dev/null", O_RDONLY);
    const int out_fd = open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int err_fd = open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (in_fd < 0 || out_fd < 0 || err_fd < 0) _exit(127);
    dup2(in_fd, 0);
    dup2(out_fd, 1);
    dup2(err_fd, 2);
    signal(SIGXFSZ, SIG_IGN);  // kept across exec: writes fail with EFBIG instead
    rlimit lim{static_cast<rlim_t>(max_file_bytes), static_cast<rlim_t>(max_file_bytes)};
    setrlimit(RLIMIT_FSIZE, &lim);
    execve(argv[0], argv.data(), environ);
    _exit(127);
  }
  return pid;
}

// Waits for a process spawn_hopper started with the same DIR and reads what it wrote. A pid of
// -1 (it never started) gives exit code -1 and no output.
inline Process wait_for(pid_t pid, const std::filesystem::path& dir) {
  Process r;
  if (pid <= 0) return r;
  int status = 0;
  waitpid(pid, &status, 0);
  if (WIFEXITED(status)) r.exit_code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) r.signal = WTERMSIG(status);
  r.out = slurp(dir / "stdout.txt");
  r.err = slurp(dir / "stderr.txt");
  return r;
}

// Runs `hopper ARGS...` to its end: exit code (or signal), stdout and stderr.
inline Process run_hopper(const std::vector<std::string>& args, const std::filesystem::path& dir) {
  return wait_for(spawn_hopper(args, dir), dir);
}

}  // namespace hopper::test
