// relight's images: the layers of a RelightImage as EXR, its beauty as an sRGB PNG.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "relight/engine.h"
#include "sampling/view_samples.h"

namespace icheat {

// Beauty (emitted + direct + edited indirect) as R,G,B, then direct.*, indirect.* (unedited), edited_indirect.*,
// as render-final lays out its layers; pixels that see nothing are 0. Atomic (write_exr).
void write_relight_exr(const std::string& path, const ViewSet& views, const RelightImage& image,
                       const nlohmann::json& metadata);
void write_relight_png(const std::string& path, const ViewSet& views, const RelightImage& image, float exposure_stops);
// The EXR and, when `png` is not empty, the PNG, all or nothing: both are written under temporary names and renamed
// only when both are complete.
void write_relight_outputs(const std::string& exr, const std::string& png, const ViewSet& views,
                           const RelightImage& image, const nlohmann::json& metadata, float exposure_stops);

}  // namespace icheat
