// The kinds of failure a run or a request can end in, and what each means for the exit code of
// `hopper` and the HTTP status of the service (STYLE.md 14: the kind decides, never the text).
// Every layer throws a Failure of the right kind: io/ SceneError (invalid input) and IoError
// (input/output), sim/ NumericalFailure and SourceError, analysis/ AveragingError.
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>

namespace hopper {

enum class FailureKind {
  InvalidInput,  // the scene or a request is wrong: nothing ran, fix the input
  Numerical,     // the simulation blew up: NaN, a particle shot out, overlaps beyond the law
  InputOutput,   // a file could not be read or written: disk full, permissions, a lock
};

// `hopper` exit codes (SPEC.md): 2 invalid input, 3 numerical failure, 1 input/output.
constexpr int exit_code(FailureKind k) {
  switch (k) {
    case FailureKind::InvalidInput: return 2;
    case FailureKind::Numerical: return 3;
    case FailureKind::InputOutput: return 1;
  }
  return 1;
}

// The service's status for a request that failed this way: 400 bad request, 422 a scene that
// parses but cannot be simulated as given, 500 the service's own files.
constexpr int http_status(FailureKind k) {
  switch (k) {
    case FailureKind::InvalidInput: return 400;
    case FailureKind::Numerical: return 422;
    case FailureKind::InputOutput: return 500;
  }
  return 500;
}

// status.json's "failure" key.
constexpr std::string_view failure_name(FailureKind k) {
  switch (k) {
    case FailureKind::InvalidInput: return "invalid_input";
    case FailureKind::Numerical: return "numerical";
    case FailureKind::InputOutput: return "input_output";
  }
  return "input_output";
}

inline bool failure_from_name(std::string_view name, FailureKind& out) {
  for (FailureKind k :
       {FailureKind::InvalidInput, FailureKind::Numerical, FailureKind::InputOutput}) {
    if (failure_name(k) == name) {
      out = k;
      return true;
    }
  }
  return false;
}

struct Failure : std::runtime_error {
  Failure(FailureKind k, const std::string& what) : std::runtime_error(what), kind(k) {}
  FailureKind kind;
};

// A file that cannot be read or written (the message names it).
struct IoError : Failure {
  explicit IoError(const std::string& what) : Failure(FailureKind::InputOutput, what) {}
};

}  // namespace hopper
