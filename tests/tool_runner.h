// Test helper: run a built tool (posix_spawn, no shell) and capture its output and exit code.
#pragma once

#include <chrono>
#include <string>
#include <vector>

namespace icheat::test {

struct RunResult {
  int exit_code = -1;  // -1 if the process was killed by a signal
  int signal = 0;      // the terminating signal, if any
  bool timed_out = false;
  std::string out, err;
};

// Runs `program` with `args` (argv[1..]), stdin from `stdin_path` (/dev/null when empty), in `cwd` if not empty.
// After `timeout` the process is killed (SIGKILL) and timed_out is set.
RunResult run_program(const std::string& program, const std::vector<std::string>& args,
                      std::chrono::milliseconds timeout = std::chrono::seconds(60), const std::string& cwd = "",
                      const std::string& stdin_path = "");

// Every tool of the build (CMake's ICHEAT_TOOLS), in definition order.
std::vector<std::string> all_tools();
// The built executable of tool `name`; throws std::invalid_argument for an unknown tool.
std::string tool_path(const std::string& name);
// run_program(tool_path(name), args).
RunResult run_tool(const std::string& name, const std::vector<std::string>& args,
                   std::chrono::milliseconds timeout = std::chrono::seconds(60));
// run_tool with stdin read from the file `stdin_path`.
RunResult run_tool_with_stdin(const std::string& name, const std::vector<std::string>& args,
                              const std::string& stdin_path,
                              std::chrono::milliseconds timeout = std::chrono::seconds(60));

// A fresh directory under the system temp dir, removed with its contents on destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }
  std::string operator/(const std::string& name) const { return path_ + "/" + name; }
  // Names of the entries, sorted: a failed tool must leave none behind.
  std::vector<std::string> entries() const;

 private:
  std::string path_;
};

// The committed fixture `name` in tests/fixtures/broken/.
std::string fixture(const std::string& name);
// The whole content of a file (empty if it cannot be read).
std::string read_text(const std::string& path);

// The lines of `text` (a final newline does not start another line).
std::vector<std::string> lines_of(const std::string& text);

}  // namespace icheat::test
