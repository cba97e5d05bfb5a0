// Command-line options that choose what a shot sees: camera, resolution and frame,
// declared once for every tool that renders or samples the scene (DESIGN §7).
#pragma once

#include <CLI/CLI.hpp>
#include <array>
#include <string>

#include "scene/scene.h"

namespace icheat {
class Container;
}

namespace icheat {

struct ShotOptions {
  std::string camera;            // name or index of a scene camera
  std::vector<float> eye, target;  // command-line camera (both or neither)
  std::vector<float> up = {0.0f, 1.0f, 0.0f};
  float fov_degrees = 45.0f;
  std::string resolution = "320x240";
  int frame = 0;
  double fps = 24.0;

  int width() const;
  int height() const;
  double time() const { return double(frame) / fps; }
};

void add_shot_options(CLI::App& app, ShotOptions& options, const std::string& default_resolution = "320x240");
// --light-units spec|compat|raw, for every tool that reads a scene (spec the default).
void add_light_units_option(CLI::App& app, LightUnits& units);
// The light units a gather set or transport header records ("light_units"; a file without
// the field was made when intensities were read as radiometric, i.e. compat).
LightUnits recorded_light_units(const Container& recorder);
// InputError (exit 3) naming `recorder` and both modes when it was made with other light
// units than `units`: its direct light and the one this run computes would disagree.
void check_light_units(const Container& recorder, LightUnits units);
// Validates the resolution format; throws UsageError with the offending text.
void validate_shot_options(const ShotOptions& options);

// The camera to use: --eye/--target if given, else --camera or the scene's first camera,
// else a camera fitted to the scene's bounds looking down -z (with a warning).
Camera resolve_camera(const SceneAsset& asset, const SceneFrame& frame, const ShotOptions& options);

}  // namespace icheat
