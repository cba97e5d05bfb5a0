// AtomicOutput: temporary file + rename, with a signal-safe registry for cleanup.
#include "core/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "core/error.h"

namespace icheat {
namespace {

// Fixed-size registry so the signal handler touches no heap and takes no lock.
constexpr int kSlots = 64;
constexpr std::size_t kPathMax = 4096;
std::array<std::atomic<bool>, kSlots> g_slot_used{};
char g_slot_path[kSlots][kPathMax];
std::atomic<unsigned> g_counter{0};

int register_temp(const std::string& path) {
  if (path.size() + 1 > kPathMax) return -1;
  for (int i = 0; i < kSlots; ++i) {
    bool expected = false;
    if (g_slot_used[i].compare_exchange_strong(expected, true)) {
      std::memcpy(g_slot_path[i], path.c_str(), path.size() + 1);
      return i;
    }
  }
  return -1;  // registry full: still atomic on success, only SIGINT cleanup is lost
}

void unregister_temp(int slot) {
  if (slot >= 0) g_slot_used[slot] = false;
}

extern "C" void cleanup_on_signal(int signo) {
  for (int i = 0; i < kSlots; ++i)
    if (g_slot_used[i]) ::unlink(g_slot_path[i]);
  std::signal(signo, SIG_DFL);
  std::raise(signo);
}

}  // namespace

AtomicOutput::AtomicOutput(std::string final_path) : final_path_(std::move(final_path)) {
  namespace fs = std::filesystem;
  fs::path target(final_path_);
  if (target.filename().empty()) throw UsageError("output path '" + final_path_ + "' names no file");
  fs::path dir = target.parent_path();
  if (!dir.empty() && !fs::is_directory(dir))
    throw RuntimeError(final_path_, "output directory '" + dir.string() + "' does not exist");
  std::string name = ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(g_counter++) + "-" +
                     target.filename().string();
  temp_path_ = (dir / name).string();
  slot_ = register_temp(temp_path_);
}

AtomicOutput::~AtomicOutput() {
  if (!committed_) ::unlink(temp_path_.c_str());
  unregister_temp(slot_);
}

void AtomicOutput::commit() {
  if (committed_) return;
  if (::access(temp_path_.c_str(), F_OK) != 0) throw RuntimeError(final_path_, "nothing was written");
  if (std::rename(temp_path_.c_str(), final_path_.c_str()) != 0)
    throw RuntimeError(final_path_, std::string("cannot rename temporary output: ") + std::strerror(errno));
  committed_ = true;
}

void write_file_atomically(const std::string& path, std::span<const std::span<const std::byte>> pieces) {
  AtomicOutput out(path);
  int fd = ::open(out.temp_path().c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw RuntimeError(path, std::string("cannot create output: ") + std::strerror(errno));
  for (auto bytes : pieces) {
    std::size_t done = 0;
    while (done < bytes.size()) {
      ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
      if (n < 0) {
        if (errno == EINTR) continue;
        int err = errno;
        ::close(fd);
        throw RuntimeError(path, std::string("write failed: ") + std::strerror(err));
      }
      done += static_cast<std::size_t>(n);
    }
  }
  if (::close(fd) != 0) throw RuntimeError(path, std::string("write failed: ") + std::strerror(errno));
  out.commit();
}

void write_file_atomically(const std::string& path, std::span<const std::byte> bytes) {
  write_file_atomically(path, std::span<const std::span<const std::byte>>(&bytes, 1));
}

void install_interrupt_cleanup() {
  static bool installed = false;
  if (installed) return;
  installed = true;
  std::signal(SIGINT, cleanup_on_signal);
  std::signal(SIGTERM, cleanup_on_signal);
}

}  // namespace icheat
