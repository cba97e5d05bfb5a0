// image-error: relative RMSE and image-mean difference of an EXR against a reference,
// the error measure every benchmark reports next to its time; with --effect, the edit
// effect of a final frame against a preview's (DESIGN §4, "Estimators that must agree").
#include "core/cli.h"
#include "core/error.h"
#include "image/image_compare.h"

using namespace icheat;

int main(int argc, char** argv) {
  Tool tool("image-error", "Relative RMSE and image-mean difference of IMAGE against REFERENCE (linear EXRs).");
  std::vector<std::string> inputs;
  std::string layer;
  bool effect = false;
  tool.add_inputs(inputs, "IMAGE REFERENCE");
  tool.app().add_option("--layer", layer, "compare LAYER.R/G/B instead of R,G,B (e.g. indirect)");
  tool.app().add_flag("--effect", effect,
                      "IMAGE is render-final --edit's frame (its edit_effect layer), REFERENCE relight's preview "
                      "(edited_indirect - indirect); IMAGE is box-filtered to REFERENCE's size if larger. Prints per "
                      "channel the mean difference over mean |effect| and the relative RMSE");
  return tool.run(argc, argv, [&] {
    if (inputs.size() != 2) throw UsageError("expected IMAGE REFERENCE");
    if (effect) {
      RgbImage final_effect = read_exr_rgb(inputs[0], "edit_effect");
      RgbImage preview = read_exr_rgb(inputs[1], "edited_indirect"), unedited = read_exr_rgb(inputs[1], "indirect");
      for (std::size_t p = 0; p < preview.pixels.size(); ++p) preview.pixels[p] -= unedited.pixels[p];
      if (final_effect.width != preview.width || final_effect.height != preview.height)
        final_effect = resample(final_effect, preview.width, preview.height);
      EffectError e = compare_effects(final_effect, preview, inputs[0]);
      if (!tool.json())
        std::printf("mean_difference %+.4f %+.4f %+.4f relative_rmse %.4f mean_abs %.6g %.6g %.6g\n",
                    e.mean_difference.x, e.mean_difference.y, e.mean_difference.z, e.relative_rmse, e.mean_abs.x,
                    e.mean_abs.y, e.mean_abs.z);
      tool.emit_json({{"mean_difference", {e.mean_difference.x, e.mean_difference.y, e.mean_difference.z}},
                      {"mean_abs", {e.mean_abs.x, e.mean_abs.y, e.mean_abs.z}},
                      {"relative_rmse", e.relative_rmse}});
      return;
    }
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
