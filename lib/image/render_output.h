// render-final's images: a RenderResult's layers as EXR, its beauty as an sRGB PNG.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "render/render.h"

namespace icheat {

// Writes the layers as one EXR: beauty as R,G,B plus direct.*, indirect.*, albedo.*,
// normal.* (X,Y,Z) and depth.Z, edit_effect.* with an edit and records.Y (1 where an irradiance
// record was made, final gathering); `metadata` goes into the header.
void write_render_exr(const std::string& path, const RenderResult& result, const nlohmann::json& metadata);
void write_render_png(const std::string& path, const RenderResult& result, float exposure_stops);

}  // namespace icheat
