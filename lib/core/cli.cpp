// Tool: option parsing (CLI11), common options, exit codes and the single error format.
#include "core/cli.h"

#include <tbb/global_control.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <new>
#include <sstream>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/version.h"

namespace icheat {

const char* toolchain_version() { return ICHEAT_VERSION_STRING; }

namespace {
const char* kExitCodeHelp =
    "Exit codes:\n"
    "  0  success\n"
    "  1  runtime failure (I/O error, out of memory, internal error)\n"
    "  2  usage error (bad command line)\n"
    "  3  invalid or mismatched input file\n"
    "  4  a requested check or error budget failed\n";

void check_readable(const std::string& path) {
  std::error_code ec;
  auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status)) throw InputError(path, "no such file");
  if (std::filesystem::is_directory(status)) throw InputError(path, "is a directory, expected a file");
  std::ifstream probe(path, std::ios::binary);
  if (!probe) throw InputError(path, "cannot be opened for reading");
}
}  // namespace

Tool::Tool(std::string name, std::string purpose) : name_(std::move(name)), app_(std::move(purpose), name_) {
  set_tool_name(name_);
  app_.footer(kExitCodeHelp);
  app_.set_version_flag("--version", std::string(name_) + " " + toolchain_version());
  app_.add_option("--threads", threads_, "worker threads (0 = all cores); output bytes do not depend on it")
      ->check(CLI::NonNegativeNumber);
  app_.add_option("--seed", seed_, "random seed; the same seed gives the same bytes")->capture_default_str();
  app_.add_flag("-q,--quiet", quiet_, "no warnings or progress on stderr");
  app_.add_flag("--json", json_, "print a machine-readable summary on stdout");
}

CLI::Option* Tool::add_input(std::string& path, const std::string& description) {
  single_inputs_.push_back(&path);
  return app_.add_option("input", path, description)->required();
}

CLI::Option* Tool::add_inputs(std::vector<std::string>& paths, const std::string& description) {
  multi_inputs_.push_back(&paths);
  return app_.add_option("inputs", paths, description)->required();
}

CLI::Option* Tool::add_output(std::string& path, const std::string& description, bool required) {
  auto* option = app_.add_option("-o,--output", path, description);
  if (required) option->required();
  return option;
}

std::string Tool::command_line_without(const std::vector<std::string>& options) const {
  std::string out;
  std::istringstream words(command_line_);
  std::string word;
  while (words >> word) {
    bool drop = false;
    for (const auto& o : options) {
      if (word == o) {
        std::string value;
        words >> value;
        drop = true;
      } else if (word.rfind(o + "=", 0) == 0) {
        drop = true;
      }
    }
    if (drop) continue;
    if (!out.empty()) out += ' ';
    out += word;
  }
  return out;
}

void Tool::emit_json(const nlohmann::json& summary) const {
  if (!json_) return;
  // Peak resident memory of the whole run, for benchmarks (DESIGN: time, error, size, memory).
  nlohmann::json out = summary;
  struct rusage usage {};
  if (out.is_object() && getrusage(RUSAGE_SELF, &usage) == 0) out["peak_memory_mib"] = double(usage.ru_maxrss) / 1024.0;
  std::cout << out.dump(2) << std::endl;
}

void Tool::info(const std::string& line) const {
  if (!quiet_) std::fprintf(stderr, "%s: %s\n", name_.c_str(), line.c_str());
}

void Tool::report(const Error& e) {
  std::fprintf(stderr, "%s: error: %s\n", name_.c_str(), e.describe().c_str());
  reported_code_ = std::max(reported_code_, static_cast<int>(e.code()));
}

int Tool::run(int argc, char** argv, const std::function<void()>& body) {
  command_line_.clear();
  reported_code_ = 0;
  // Recorded in every output's header. --threads is left out: it never changes the
  // output, and the bytes must be the same for any thread count (DESIGN §7).
  for (int i = 0; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--threads" && i + 1 < argc) {
      ++i;
      continue;
    }
    if (arg.rfind("--threads=", 0) == 0) continue;
    if (!command_line_.empty()) command_line_ += ' ';
    command_line_ += arg;
  }
  try {
    app_.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::cout << app_.help();
    return 0;
  } catch (const CLI::CallForAllHelp&) {
    std::cout << app_.help("", CLI::AppFormatMode::All);
    return 0;
  } catch (const CLI::CallForVersion&) {
    std::cout << app_.version() << std::endl;
    return 0;
  } catch (const CLI::ParseError& e) {
    std::string message = e.what();
    if (!message.empty() && std::isupper(static_cast<unsigned char>(message[0])))
      message[0] = static_cast<char>(std::tolower(static_cast<unsigned char>(message[0])));
    std::fprintf(stderr, "%s: error: %s\n%s: run '%s --help' for usage\n", name_.c_str(), message.c_str(),
                 name_.c_str(), name_.c_str());
    return static_cast<int>(ExitCode::UsageError);
  }
  set_quiet(quiet_);
  install_interrupt_cleanup();
  try {
    std::unique_ptr<tbb::global_control> limit;
    if (threads_ > 0)
      limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads_);
    for (auto* path : single_inputs_)
      if (!path->empty()) check_readable(*path);
    for (auto* paths : multi_inputs_)
      for (auto& path : *paths) check_readable(path);
    body();
    return reported_code_;
  } catch (const Error& e) {
    std::fprintf(stderr, "%s: error: %s\n", name_.c_str(), e.describe().c_str());
    return static_cast<int>(e.code());
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "%s: error: out of memory\n", name_.c_str());
    return static_cast<int>(ExitCode::RuntimeFailure);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: internal error: %s\n", name_.c_str(), e.what());
    return static_cast<int>(ExitCode::RuntimeFailure);
  }
}

}  // namespace icheat
