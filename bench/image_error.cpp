// image-error: relative RMSE and image-mean difference of an EXR against a reference,
// the error measure every benchmark reports next to its time.
#include "core/cli.h"
#include "core/error.h"
#include "image/image_compare.h"

using namespace icheat;

int main(int argc, char** argv) {
  Tool tool("image-error", "Relative RMSE and image-mean difference of IMAGE against REFERENCE (linear EXRs).");
  std::vector<std::string> inputs;
  std::string layer;
  tool.add_inputs(inputs, "IMAGE REFERENCE");
  tool.app().add_option("--layer", layer, "compare LAYER.R/G/B instead of R,G,B (e.g. indirect)");
  return tool.run(argc, argv, [&] {
    if (inputs.size() != 2) throw UsageError("expected IMAGE REFERENCE");
    ImageError e = compare_images(read_exr_rgb(inputs[0], layer), read_exr_rgb(inputs[1], layer), inputs[0]);
    if (!tool.json())
      std::printf("relative_rmse %.6g relative_mean_difference %+.6g mean %.6g reference_mean %.6g\n", e.relative_rmse,
                  e.relative_mean_difference, e.mean_a, e.mean_b);
    tool.emit_json({{"relative_rmse", e.relative_rmse},
                    {"relative_mean_difference", e.relative_mean_difference},
                    {"mean", e.mean_a},
                    {"reference_mean", e.mean_b}});
  });
}
