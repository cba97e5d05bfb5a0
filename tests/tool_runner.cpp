// posix_spawn + poll based runner for the command-line tests.
#include "tool_runner.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <system_error>

extern char** environ;

namespace icheat::test {
namespace {

// "a=x,b=y" → {a: x, b: y}. The CMake list of tools arrives as ICHEAT_TOOL_PATHS.
std::vector<std::pair<std::string, std::string>> parse_tool_paths() {
  std::vector<std::pair<std::string, std::string>> tools;
  std::stringstream list(ICHEAT_TOOL_PATHS);
  std::string item;
  while (std::getline(list, item, ',')) {
    auto eq = item.find('=');
    if (eq == std::string::npos) throw std::logic_error("bad ICHEAT_TOOL_PATHS entry: " + item);
    tools.emplace_back(item.substr(0, eq), item.substr(eq + 1));
  }
  return tools;
}

[[noreturn]] void fail(const std::string& what, int err) {
  throw std::system_error(err, std::generic_category(), what);
}

}  // namespace

RunResult run_program(const std::string& program, const std::vector<std::string>& args,
                      std::chrono::milliseconds timeout, const std::string& cwd, const std::string& stdin_path) {
  int out_pipe[2], err_pipe[2];
  if (::pipe2(out_pipe, O_CLOEXEC) != 0) fail("pipe", errno);
  if (::pipe2(err_pipe, O_CLOEXEC) != 0) {
    int e = errno;
    ::close(out_pipe[0]);
    ::close(out_pipe[1]);
    fail("pipe", e);
  }

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, stdin_path.empty() ? "/dev/null" : stdin_path.c_str(), O_RDONLY, 0);
  posix_spawn_file_actions_adddup2(&actions, out_pipe[1], 1);
  posix_spawn_file_actions_adddup2(&actions, err_pipe[1], 2);
  if (!cwd.empty()) posix_spawn_file_actions_addchdir_np(&actions, cwd.c_str());

  std::vector<std::string> argv_storage;
  argv_storage.push_back(program);
  argv_storage.insert(argv_storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_storage) argv.push_back(a.data());
  argv.push_back(nullptr);

  pid_t pid = 0;
  int spawn_error = ::posix_spawn(&pid, program.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(out_pipe[1]);
  ::close(err_pipe[1]);
  if (spawn_error != 0) {
    ::close(out_pipe[0]);
    ::close(err_pipe[0]);
    fail("posix_spawn " + program, spawn_error);
  }

  // Drain both pipes together: a child blocked on a full stderr pipe would never exit.
  RunResult result;
  auto deadline = std::chrono::steady_clock::now() + timeout;
  pollfd fds[2] = {{out_pipe[0], POLLIN, 0}, {err_pipe[0], POLLIN, 0}};
  std::string* sinks[2] = {&result.out, &result.err};
  int open_fds = 2;
  char buffer[65536];
  while (open_fds > 0) {
    auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0 && !result.timed_out) {
      ::kill(pid, SIGKILL);  // the pipes then reach EOF, unless a grandchild holds them
      result.timed_out = true;
    }
    if (result.timed_out && left < -std::chrono::seconds(5)) break;
    int ready = ::poll(fds, 2, result.timed_out ? 1000 : static_cast<int>(std::max<long long>(left.count(), 1)));
    if (ready < 0 && errno != EINTR) break;
    for (int i = 0; i < 2; ++i) {
      if (fds[i].fd < 0 || !(fds[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      ssize_t n = ::read(fds[i].fd, buffer, sizeof buffer);
      if (n > 0) {
        sinks[i]->append(buffer, static_cast<std::size_t>(n));
      } else if (n == 0 || errno != EINTR) {
        ::close(fds[i].fd);
        fds[i].fd = -1;
        --open_fds;
      }
    }
  }
  for (auto& fd : fds)
    if (fd.fd >= 0) ::close(fd.fd);

  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (WIFEXITED(status)) result.exit_code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) result.signal = WTERMSIG(status);
  return result;
}

std::vector<std::string> all_tools() {
  std::vector<std::string> names;
  for (auto& [name, path] : parse_tool_paths()) names.push_back(name);
  return names;
}

std::string tool_path(const std::string& name) {
  for (auto& [tool, path] : parse_tool_paths())
    if (tool == name) return path;
  throw std::invalid_argument("no tool named '" + name + "' in ICHEAT_TOOL_PATHS");
}

RunResult run_tool(const std::string& name, const std::vector<std::string>& args, std::chrono::milliseconds timeout) {
  return run_program(tool_path(name), args, timeout);
}

RunResult run_tool_with_stdin(const std::string& name, const std::vector<std::string>& args,
                              const std::string& stdin_path, std::chrono::milliseconds timeout) {
  return run_program(tool_path(name), args, timeout, "", stdin_path);
}

TempDir::TempDir() {
  std::string pattern = (std::filesystem::temp_directory_path() / "icheat-test-XXXXXX").string();
  if (!::mkdtemp(pattern.data())) fail("mkdtemp", errno);
  path_ = pattern;
}

TempDir::~TempDir() {
  std::error_code ignored;
  std::filesystem::remove_all(path_, ignored);
}

std::vector<std::string> TempDir::entries() const {
  std::vector<std::string> names;
  for (auto& entry : std::filesystem::directory_iterator(path_)) names.push_back(entry.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

std::string fixture(const std::string& name) {
  return std::string(ICHEAT_SOURCE_DIR) + "/tests/fixtures/broken/" + name;
}

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream content;
  content << in.rdbuf();
  return content.str();
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::stringstream in(text);
  std::string line;
  while (std::getline(in, line)) lines.push_back(line);
  return lines;
}

}  // namespace icheat::test
