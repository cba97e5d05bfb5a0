// Image outputs shared by inspect and the renderers: float32 EXR with named channels and
// layers, and 8-bit sRGB PNG previews from linear radiance. Both write atomically.
#pragma once

#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <vector>

namespace icheat {

// Pixels are interleaved: channel c of pixel (x, y), y = 0 at the top, is
// pixels[(y * width + x) * channel_names.size() + c].
//
// Channel names follow the EXR convention: "R", "G", "B", "A", "Y" for the default layer,
// "layer.channel" (e.g. "beauty.R", "direct.G") for further layers in the same file.
//
// `metadata` is a JSON object of header attributes: strings, integers and floats are
// written as such, anything else as its JSON text ("icheat:command_line", "icheat:scene_hash",
// ...). The special key "compression" picks the EXR compression (default "zip", lossless).
// No DateTime is written unless `metadata` has one, so equal inputs give equal bytes.
//
// Throws std::logic_error for inconsistent arguments (a programming error) and
// RuntimeError naming `path` if any value is not finite (NaN, ±Inf: the count, the first
// channel and pixel) or the file cannot be written; nothing is left behind then.
void write_exr(const std::string& path, int width, int height, const std::vector<std::string>& channel_names,
               std::span<const float> pixels, const nlohmann::json& metadata = nlohmann::json::object());

// An 8-bit sRGB preview of linear values: v * 2^exposure_stops, clamped to [0, 1], sRGB
// encoded; NaN becomes 0. `channels` is 1 (grey), 2 (grey + alpha), 3 (RGB) or 4 (RGBA);
// alpha is clamped but neither exposed nor sRGB-encoded, and colour is not divided by it
// (straight alpha, as PNG stores it).
void write_png(const std::string& path, int width, int height, int channels, std::span<const float> pixels,
               float exposure_stops = 0.f, const nlohmann::json& metadata = nlohmann::json::object());

// The sRGB transfer function of a linear value already in [0, 1], rounded to 8 bits.
unsigned char linear_to_srgb8(float linear);

// Channel names for `count` channels of one layer: 1 → Y; 2..4 → the first `count` of
// R, G, B, A; prefixed "layer." when `layer` is not empty. Throws std::logic_error otherwise.
std::vector<std::string> default_channel_names(int count, const std::string& layer = "");

}  // namespace icheat
