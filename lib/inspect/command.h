// The `inspect` command's behaviour behind its thin main: modes, file loop and exports.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace icheat {

class Tool;

struct InspectOptions {
  std::vector<std::string> files;
  std::string kind;  // --kind: every file must be of this kind
  bool verify = false;
  bool header = false;
  std::string section;
  std::optional<std::uint64_t> row;
  std::uint64_t limit = 1000;  // 0 = all
  std::string export_format;   // csv, npy, exr; empty = dump to stdout
  std::string output;
  std::string image;                      // --image QUANTITY (transport, edit, cedit)
  std::optional<std::uint64_t> decode_row;  // --decode-row I (transport, edit, cedit)
  bool compare = false;                     // --compare A.exr B.exr: side-by-side PNG a | b | difference
  float exposure = 0.0f;                    // --exposure (stops) of the --compare PNG
};

// Runs one inspect invocation. Summary and --verify modes report each bad file through
// tool.report() and go on; with --json they print {"files": [per file: a summary, or
// {"file", "ok", "kind"|"error"}], "bad_files": N}. The other modes take one file and
// throw on the first error.
// Option combinations the parser cannot express (FILE counts, shapes) are UsageErrors.
void run_inspect(const InspectOptions& options, Tool& tool);

}  // namespace icheat
