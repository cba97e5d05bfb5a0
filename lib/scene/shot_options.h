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
// --frame N for the tools that read a transport (apply-edit, relight, interp-keys): the frame
// of the shot to read it as, when frames of equal camera and geometry share one transport
// (load_shot_inputs checks the state keys); `frame` stays -1 (the transport's own) without it.
void add_transport_frame_option(CLI::App& app, int& frame);
// A frame list as Makefile.shots' FRAMES writes it: numbers and FIRST-LAST ranges separated by
// spaces or commas ("0-47", "0 5 9-12"), in the order given. UsageError naming the text.
std::vector<int> parse_frame_list(const std::string& text);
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

// The state key (frame_state_key) of frame `frame` of the shot these options describe: its
// camera resolved as precompute-transport resolves it, and its geometry.
std::uint64_t shot_state_key(const SceneAsset& asset, ShotOptions options, int frame);

}  // namespace icheat
