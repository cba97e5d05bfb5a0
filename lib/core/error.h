// The one error path of the toolchain: typed exceptions carrying an exit code and the
// file they concern. Library code throws; only tools/ mains turn them into exit codes.
#pragma once

#include <stdexcept>
#include <string>

namespace icheat {

// DESIGN §7: the same exit codes in every tool, listed in every --help.
enum class ExitCode : int {
  Success = 0,
  RuntimeFailure = 1,  // I/O failure, out of memory, internal error
  UsageError = 2,      // bad command line
  InvalidInput = 3,    // an input file is malformed, of the wrong kind, or mismatched
  CheckFailed = 4,     // a requested check or error budget failed
};

// `file` may be empty when the fact concerns no file (e.g. a bad option value).
class Error : public std::runtime_error {
 public:
  Error(ExitCode code, std::string file, const std::string& fact)
      : std::runtime_error(fact), code_(code), file_(std::move(file)) {}
  ExitCode code() const { return code_; }
  const std::string& file() const { return file_; }
  const char* fact() const { return what(); }
  // "file: fact" or "fact" — the part after "tool: error: ".
  std::string describe() const { return file_.empty() ? std::string(what()) : file_ + ": " + what(); }

 private:
  ExitCode code_;
  std::string file_;
};

struct InputError : Error {
  InputError(std::string file, const std::string& fact) : Error(ExitCode::InvalidInput, std::move(file), fact) {}
};
struct UsageError : Error {
  explicit UsageError(const std::string& fact) : Error(ExitCode::UsageError, "", fact) {}
};
struct RuntimeError : Error {
  RuntimeError(std::string file, const std::string& fact) : Error(ExitCode::RuntimeFailure, std::move(file), fact) {}
};
struct CheckError : Error {
  CheckError(std::string file, const std::string& fact) : Error(ExitCode::CheckFailed, std::move(file), fact) {}
};

// Warnings go to stderr in the tool's format unless the tool runs with --quiet.
void warn(const std::string& message);
void set_quiet(bool quiet);
bool is_quiet();
void set_tool_name(const std::string& name);
const std::string& tool_name();

}  // namespace icheat
