// compress-edits: a raw edit's rows into the gather set's Haar basis, culled → cedit.
#include <filesystem>
#include <map>

#include "core/cli.h"
#include "core/error.h"
#include "core/hash.h"
#include "edit/compress.h"
#include "io/container.h"

using namespace icheat;

int main(int argc, char** argv) {
  Tool tool("compress-edits", "Compress a raw edit (.edit) into wavelet rows (.cedit): the committed edit.");
  std::string input, output;
  EditCompressOptions options;
  double budget = -1;
  auto& app = tool.app();
  tool.add_input(input, "raw edit file from apply-edit");
  tool.add_output(output, "output compressed edit (.cedit)");
  app.add_option("--keep", options.keep, "coefficients kept per row of D and of O (0 = all nonzero)")->capture_default_str();
  app.add_option("--max-error", options.max_error, "keep as few as meet this relative L2 error per row (instead of --keep)")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--storage", options.half_storage,
                 "half: values as half floats times a per-row power-of-two scale and 16-bit indices when M <= 65536 "
                 "(8 bytes per coefficient, the rounding included in the reported row error); float: 16 bytes, exact")
      ->transform(CLI::CheckedTransformer(std::map<std::string, bool>{{"half", true}, {"float", false}}))
      ->default_str("half");
  app.add_option("--error-budget", budget, "exit 4 if any row's relative error exceeds this")->check(CLI::Range(0.0, 1.0));
  return tool.run(argc, argv, [&] {
    Container file = Container::open(input, "edit");
    EditData raw = read_edit_file(file, "edit");
    nlohmann::json report;
    EditData c = compress_edit(raw, options, report);
    c.header["tool"] = tool.name();
    c.header["command_line"] = tool.command_line();
    c.header[content_hash_key("raw_edit")] = content_hash_hex(file);
    // The header holds what the file is, not how long it took: equal inputs, equal bytes.
    c.header["compression"] = report;
    c.header["compression"].erase("seconds");
    c.header["keep"] = options.keep;
    c.header["max_error"] = options.max_error;
    if (budget >= 0 && report["max_row_error"].get<double>() > budget)
      throw CheckError(input, "row error " + std::to_string(report["max_row_error"].get<double>()) +
                                  " exceeds the budget " + std::to_string(budget));
    write_edit_file(output, c);
    report["file_bytes"] = std::filesystem::file_size(output);
    tool.info("wrote " + output + ": " + std::to_string(c.rows.size()) + " rows, " +
              std::to_string(report["coefficients"].get<std::size_t>()) + " coefficients, " +
              std::to_string(report["file_bytes"].get<std::size_t>() / 1024) + " KiB (the raw edit's rows: " +
              std::to_string(report["raw_bytes"].get<std::size_t>() / 1024) + " KiB), max row error " +
              std::to_string(report["max_row_error"].get<double>()));
    report["output"] = output;
    tool.emit_json(report);
  });
}
