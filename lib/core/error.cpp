// Warning output shared by all tools (errors are printed by Tool::run).
#include "core/error.h"

#include <atomic>
#include <cstdio>
#include <mutex>

namespace icheat {
namespace {
std::atomic<bool> g_quiet{false};
std::string g_tool = "icheat";
std::mutex g_stderr_mutex;
}  // namespace

void set_quiet(bool quiet) { g_quiet = quiet; }
bool is_quiet() { return g_quiet; }
void set_tool_name(const std::string& name) { g_tool = name; }
const std::string& tool_name() { return g_tool; }

void warn(const std::string& message) {
  if (g_quiet) return;
  std::lock_guard<std::mutex> lock(g_stderr_mutex);
  std::fprintf(stderr, "%s: warning: %s\n", g_tool.c_str(), message.c_str());
}

}  // namespace icheat
