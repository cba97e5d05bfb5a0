// Outputs appear only complete (LLVM ToolOutputFile style): a tool writes to a temporary
// name beside the target and renames on success; on failure, exception or SIGINT the
// temporary is removed, so make never sees a truncated file.
#pragma once

#include <cstddef>
#include <span>
#include <string>

namespace icheat {

class AtomicOutput {
 public:
  explicit AtomicOutput(std::string final_path);
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;
  ~AtomicOutput();

  // Write here. Keeps the target's extension, since image writers choose the format by it.
  const std::string& temp_path() const { return temp_path_; }
  const std::string& path() const { return final_path_; }
  // Renames the temporary onto the target; throws RuntimeError naming the target.
  void commit();

 private:
  std::string final_path_;
  std::string temp_path_;
  int slot_ = -1;
  bool committed_ = false;
};

// Writes `bytes` (or the concatenation of `pieces`) to `path` through an AtomicOutput.
void write_file_atomically(const std::string& path, std::span<const std::byte> bytes);
void write_file_atomically(const std::string& path, std::span<const std::span<const std::byte>> pieces);

// SIGINT/SIGTERM remove every uncommitted temporary, then the signal proceeds.
void install_interrupt_cleanup();

}  // namespace icheat
