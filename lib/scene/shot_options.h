// Command-line options that choose what a shot sees: camera, resolution and frame,
// declared once for every tool that renders or samples the scene (DESIGN §7).
#pragma once

#include <CLI/CLI.hpp>
#include <array>
#include <string>

#include "scene/scene.h"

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
// Validates the resolution format; throws UsageError with the offending text.
void validate_shot_options(const ShotOptions& options);

// The camera to use: --eye/--target if given, else --camera or the scene's first camera,
// else a camera fitted to the scene's bounds looking down -z (with a warning).
Camera resolve_camera(const SceneAsset& asset, const SceneFrame& frame, const ShotOptions& options);

}  // namespace icheat
