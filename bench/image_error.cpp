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
  bool effect = false, final_reference = false;
  std::vector<int> window;
  tool.add_inputs(inputs, "IMAGE REFERENCE");
  tool.app().add_option("--layer", layer, "compare LAYER.R/G/B instead of R,G,B (e.g. indirect)");
  tool.app().add_flag("--effect", effect,
                      "IMAGE is render-final --edit's frame (its edit_effect layer), REFERENCE relight's preview "
                      "(edited_indirect - indirect); IMAGE is box-filtered to REFERENCE's size if larger. Prints per "
                      "channel the mean difference over mean |effect| and the relative RMSE");
  tool.app().add_flag("--final-reference", final_reference,
                      "with --effect: REFERENCE is a render-final --edit frame too (its edit_effect layer), e.g. the "
                      "same edit rendered at another resolution");
  tool.app()
      .add_option("--window", window, "compare only the pixels of the window X,Y,W,H (top-left corner, size)")
      ->delimiter(',')
      ->expected(4);
  return tool.run(argc, argv, [&] {
    if (inputs.size() != 2) throw UsageError("expected IMAGE REFERENCE");
    if (final_reference && !effect) throw UsageError("--final-reference needs --effect");
    if (effect) {
      if (!window.empty()) throw UsageError("--window and --effect do not combine");
      RgbImage final_effect = read_exr_rgb(inputs[0], "edit_effect");
      RgbImage preview = read_exr_rgb(inputs[1], final_reference ? "edit_effect" : "edited_indirect");
      if (!final_reference) {
        RgbImage unedited = read_exr_rgb(inputs[1], "indirect");
        for (std::size_t p = 0; p < preview.pixels.size(); ++p) preview.pixels[p] -= unedited.pixels[p];
      }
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
    RgbImage a = read_exr_rgb(inputs[0], layer), b = read_exr_rgb(inputs[1], layer);
    if (!window.empty()) {
      int x0 = window[0], y0 = window[1], w = window[2], h = window[3];
      if (x0 < 0 || y0 < 0 || w <= 0 || h <= 0 || x0 + w > b.width || y0 + h > b.height)
        throw UsageError("--window " + std::to_string(x0) + "," + std::to_string(y0) + "," + std::to_string(w) + "," +
                         std::to_string(h) + " is not inside the " + std::to_string(b.width) + "x" +
                         std::to_string(b.height) + " reference");
      auto crop = [&](const RgbImage& im) {
        RgbImage out{w, h, {}};
        if (im.width != b.width || im.height != b.height) return im;  // compare_images reports the size mismatch
        for (int y = y0; y < y0 + h; ++y)
          for (int x = x0; x < x0 + w; ++x) out.pixels.push_back(im.pixels[std::size_t(y) * std::size_t(im.width) + std::size_t(x)]);
        return out;
      };
      a = crop(a);
      b = crop(b);
    }
    ImageError e = compare_images(a, b, inputs[0]);
    if (!tool.json())
      std::printf("relative_rmse %.6g relative_mean_difference %+.6g mean %.6g reference_mean %.6g\n", e.relative_rmse,
                  e.relative_mean_difference, e.mean_a, e.mean_b);
    tool.emit_json({{"relative_rmse", e.relative_rmse},
                    {"relative_mean_difference", e.relative_mean_difference},
                    {"mean", e.mean_a},
                    {"reference_mean", e.mean_b}});
  });
}
