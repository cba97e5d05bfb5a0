// inspect: summaries, verification, dumps and CSV / NPY / EXR exports of container files.
#include "inspect/command.h"

#include <fstream>
#include <iostream>
#include <limits>

#include "core/atomic_file.h"
#include "core/cli.h"
#include "core/error.h"
#include "inspect/views.h"
#include "io/container.h"
#include "image/image.h"
#include "image/image_compare.h"
#include "io/inspect.h"
#include "io/npy.h"

namespace icheat {
namespace {

void export_csv(const ArrayView& view, const std::string& path) {
  AtomicOutput out(path);
  {
    std::ofstream file(out.temp_path(), std::ios::binary);
    if (!file) throw RuntimeError(path, "cannot create output");
    write_csv(file, view);
    file.flush();
    if (!file) throw RuntimeError(path, "write failed");
  }
  out.commit();
}

void export_exr(const ArrayView& view, const std::string& path, const Tool& tool) {
  const auto& shape = view.shape;
  bool image_shape = (shape.size() == 2 || (shape.size() == 3 && shape[2] >= 1 && shape[2] <= 4));
  constexpr auto kMaxSide = static_cast<std::uint64_t>(std::numeric_limits<int>::max());
  if (!image_shape || shape[0] == 0 || shape[1] == 0 || shape[0] > kMaxSide || shape[1] > kMaxSide)
    throw UsageError("--export exr needs a section of shape [h,w] or [h,w,c] with c <= 4; " + view.label() +
                     " has shape " + shape_text(shape));
  int channels = shape.size() == 2 ? 1 : static_cast<int>(shape[2]);
  std::vector<float> pixels(static_cast<std::size_t>(view.count()));
  for (std::size_t i = 0; i < pixels.size(); ++i) pixels[i] = static_cast<float>(value_as_double(view, i));
  nlohmann::json metadata = {{"Software", tool.name() + " " + toolchain_version()},
                             {"icheat:source", view.file},
                             {"icheat:section", view.section},
                             {"icheat:dtype", dtype_name(view.dtype)}};
  if (view.row) metadata["icheat:row"] = std::to_string(*view.row);
  write_exr(path, static_cast<int>(shape[1]), static_cast<int>(shape[0]), default_channel_names(channels), pixels,
            metadata);
}

// Summary and --verify: every file, reporting each bad one and going on (idiff style).
void run_per_file(const InspectOptions& options, Tool& tool) {
  nlohmann::json files = nlohmann::json::array();
  std::size_t bad = 0;
  bool first = true;
  for (const std::string& path : options.files) {
    try {
      Container container = Container::open(path, options.kind);
      if (options.verify) {
        if (tool.json())
          files.push_back({{"file", path}, {"ok", true}, {"kind", container.kind()}});
        else
          std::cout << path << ": ok\n";
      } else if (tool.json()) {
        files.push_back(summary_json(container));
      } else {
        if (!first) std::cout << '\n';
        print_summary(std::cout, container);
      }
      first = false;
    } catch (const Error& e) {
      tool.report(e);
      ++bad;
      files.push_back({{"file", path}, {"ok", false}, {"error", e.fact()}});
    }
    std::cout.flush();  // keep stdout lines in step with the error lines on stderr
  }
  tool.emit_json({{"files", files}, {"bad_files", bad}});
}

}  // namespace

void run_inspect(const InspectOptions& options, Tool& tool) {
  if (options.compare) {
    if (options.files.size() != 2 || options.output.empty())
      throw UsageError("--compare takes exactly two EXRs (A B) and -o OUT.png");
    RgbImage a = read_exr_rgb(options.files[0]), b = read_exr_rgb(options.files[1]);
    write_comparison_png(options.output, a, b, options.exposure, kComparisonDifferenceGain,
                         options.files[0] + " against " + options.files[1]);
    ImageError e = compare_images(a, b, options.files[0]);
    tool.emit_json({{"files", options.files},
                    {"output", options.output},
                    {"relative_rmse", e.relative_rmse},
                    {"relative_mean_difference", e.relative_mean_difference}});
    return;
  }
  if (!options.image.empty() || options.decode_row) {
    if (options.files.size() != 1 || options.output.empty())
      throw UsageError("--image and --decode-row take exactly one FILE and -o OUT");
    Container container = Container::open(options.files[0], options.kind);
    if (!options.image.empty()) write_quantity_image(container, options.image, options.output);
    else write_decoded_row(container, *options.decode_row, options.output);
    tool.emit_json({{"file", options.files[0]}, {"output", options.output}});
    return;
  }
  bool single = options.header || !options.section.empty();
  if (single && options.files.size() != 1)
    throw UsageError(std::string(options.header ? "--header" : "--section") + " takes exactly one FILE, got " +
                     std::to_string(options.files.size()));
  if (!single) return run_per_file(options, tool);

  Container container = Container::open(options.files[0], options.kind);
  if (options.header) {
    std::cout << container.header().dump(2) << '\n';
    return;
  }
  ArrayView view = section_view(container, options.section, options.row);
  if (options.export_format.empty()) {
    if (tool.json())
      tool.emit_json(values_json(view, options.limit));
    else
      print_values(std::cout, view, options.limit);
    return;
  }
  if (options.export_format == "csv")
    export_csv(view, options.output);
  else if (options.export_format == "npy")
    write_npy(options.output, view.dtype, view.shape, view.bytes);
  else if (options.export_format == "exr")
    export_exr(view, options.output, tool);
  else
    throw UsageError("--export: unknown format '" + options.export_format + "' (csv, npy or exr)");
  tool.emit_json({{"file", view.file},
                  {"section", view.section},
                  {"row", view.row ? nlohmann::json(*view.row) : nlohmann::json(nullptr)},
                  {"format", options.export_format},
                  {"output", options.output},
                  {"dtype", dtype_name(view.dtype)},
                  {"shape", view.shape}});
}

}  // namespace icheat
