// The command-line contract of DESIGN §7, implemented once: every tool is a Tool.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace icheat {

class Error;

class Tool {
 public:
  // `name` is the executable's name; `purpose` is the one-line description for --help.
  Tool(std::string name, std::string purpose);

  CLI::App& app() { return app_; }

  // A positional input file; after parsing, a missing or unreadable file is exit 3.
  CLI::Option* add_input(std::string& path, const std::string& description);
  CLI::Option* add_inputs(std::vector<std::string>& paths, const std::string& description);
  // -o/--output. `required` makes its absence a usage error.
  CLI::Option* add_output(std::string& path, const std::string& description, bool required = true);

  // Parses, installs the common options' effects, runs `body`, maps exceptions to exit
  // codes and prints "tool: error: <file>: <fact>". Never calls exit().
  int run(int argc, char** argv, const std::function<void()>& body);

  int threads() const { return threads_; }
  std::uint64_t seed() const { return seed_; }
  bool quiet() const { return quiet_; }
  bool json() const { return json_; }
  const std::string& name() const { return name_; }
  // The command line as given, for file headers and EXR metadata.
  const std::string& command_line() const { return command_line_; }
  // The command line without the given options and their values (e.g. "--rows", "-o"):
  // for headers that must not depend on how a job was split or where it was written.
  std::string command_line_without(const std::vector<std::string>& options_with_values) const;

  // Prints the machine-readable summary on stdout when --json was given.
  void emit_json(const nlohmann::json& summary) const;
  // Human-readable progress or result line on stderr, unless --quiet.
  void info(const std::string& line) const;
  // Multi-file tools (idiff style): print `e` in the one error format and go on; run() then
  // returns the highest exit code reported, unless the body throws.
  void report(const Error& e);

 private:
  std::string name_;
  CLI::App app_;
  int threads_ = 0;
  std::uint64_t seed_ = 1;
  bool quiet_ = false;
  bool json_ = false;
  std::string command_line_;
  int reported_code_ = 0;
  std::vector<std::string*> single_inputs_;
  std::vector<std::vector<std::string>*> multi_inputs_;
};

// The version string printed by --version and written into every file header.
const char* toolchain_version();

}  // namespace icheat
