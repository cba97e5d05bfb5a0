// Shot options: parsing and camera resolution.
#include "scene/shot_options.h"

#include <cmath>
#include <map>
#include <optional>
#include <regex>

#include "core/error.h"
#include "core/math.h"
#include "io/container.h"

namespace icheat {

namespace {
std::pair<int, int> parse_resolution(const std::string& text) {
  static const std::regex pattern(R"(^([1-9][0-9]{0,4})x([1-9][0-9]{0,4})$)");
  std::smatch m;
  if (!std::regex_match(text, m, pattern)) throw UsageError("--res '" + text + "' is not WIDTHxHEIGHT (e.g. 320x240)");
  int w = std::stoi(m[1]), h = std::stoi(m[2]);
  if (w > 16384 || h > 16384) throw UsageError("--res '" + text + "' exceeds 16384 in a dimension");
  return {w, h};
}
}  // namespace

int ShotOptions::width() const { return parse_resolution(resolution).first; }
int ShotOptions::height() const { return parse_resolution(resolution).second; }

void add_shot_options(CLI::App& app, ShotOptions& o, const std::string& default_resolution) {
  o.resolution = default_resolution;
  app.add_option("--res", o.resolution, "image resolution WIDTHxHEIGHT")->capture_default_str();
  app.add_option("--camera", o.camera, "scene camera by node/camera name or index (default: the first)");
  app.add_option("--eye", o.eye, "command-line camera position X Y Z (with --target)")->expected(3);
  app.add_option("--target", o.target, "command-line camera look-at point X Y Z (with --eye)")->expected(3);
  app.add_option("--up", o.up, "command-line camera up vector X Y Z")->expected(3)->capture_default_str();
  app.add_option("--fov", o.fov_degrees, "command-line camera vertical field of view, degrees")
      ->check(CLI::Range(1.0f, 179.0f))
      ->capture_default_str();
  app.add_option("--frame", o.frame, "frame number; scene time is frame / fps")->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--fps", o.fps, "frames per second of the shot")->check(CLI::PositiveNumber)->capture_default_str();
}

void add_transport_frame_option(CLI::App& app, int& frame) {
  app.add_option("--frame", frame,
                 "read the transport as this frame of the shot (scene time frame / fps, for the lights and the keys): "
                 "a frame whose camera and geometry equal the transport's (the same state key, precompute-transport "
                 "--state-keys) shares its transport; any other frame is exit 3 (default: the transport's own frame)")
      ->check(CLI::NonNegativeNumber);
}

std::vector<int> parse_frame_list(const std::string& text) {
  static const std::regex item(R"(^([0-9]{1,7})(-([0-9]{1,7}))?$)");
  std::vector<int> frames;
  std::string token;
  auto flush = [&] {
    if (token.empty()) return;
    std::smatch m;
    if (!std::regex_match(token, m, item)) throw UsageError("frame list '" + text + "': '" + token + "' is not N or FIRST-LAST");
    int a = std::stoi(m[1]), b = m[3].matched ? std::stoi(m[3]) : a;
    if (b < a) throw UsageError("frame list '" + text + "': range '" + token + "' runs backwards");
    for (int f = a; f <= b; ++f) frames.push_back(f);
    token.clear();
  };
  for (char c : text) {
    if (c == ' ' || c == ',' || c == '\t') flush();
    else token += c;
  }
  flush();
  if (frames.empty()) throw UsageError("frame list '" + text + "' names no frame");
  return frames;
}

void add_light_units_option(CLI::App& app, LightUnits& units) {
  static const std::map<std::string, LightUnits> names = {
      {"spec", LightUnits::Spec}, {"compat", LightUnits::Compat}, {"raw", LightUnits::Raw}};
  app.add_option("--light-units", units,
                 "how the scene's KHR_lights_punctual intensities are read (Blender's lighting modes): spec = "
                 "candela and lux (the glTF specification, 683 lm/W), compat = W/sr and W/m² (Unitless), raw = "
                 "watts of a point/spot light and W/m² of a sun (Raw)")
      ->transform(CLI::CheckedTransformer(names, CLI::ignore_case))
      ->default_str("spec");
}

LightUnits recorded_light_units(const Container& recorder) {
  auto it = recorder.header().find("light_units");
  if (it == recorder.header().end()) return LightUnits::Compat;
  for (LightUnits u : {LightUnits::Spec, LightUnits::Compat, LightUnits::Raw})
    if (it->is_string() && it->get<std::string>() == light_units_name(u)) return u;
  throw InputError(recorder.path(), "header field 'light_units' is not spec, compat or raw");
}

void check_light_units(const Container& recorder, LightUnits units) {
  LightUnits recorded = recorded_light_units(recorder);
  if (recorded != units)
    throw InputError(recorder.path(), std::string("was made with --light-units ") + light_units_name(recorded) +
                                          ", this run reads the scene with --light-units " + light_units_name(units));
}

void validate_shot_options(const ShotOptions& o) {
  parse_resolution(o.resolution);
  if (o.eye.empty() != o.target.empty()) throw UsageError("--eye and --target go together");
  if (!o.eye.empty() && !o.camera.empty()) throw UsageError("--camera cannot be combined with --eye/--target");
}

namespace {
// resolve_camera; `given` (the frame at o.time()) is built here when null and the camera is fitted to the bounds.
Camera resolve(const SceneAsset& asset, const SceneFrame* given, const ShotOptions& o) {
  validate_shot_options(o);
  constexpr float kDegrees = kPi / 180.0f;
  if (!o.eye.empty()) {
    return look_at_camera({o.eye[0], o.eye[1], o.eye[2]}, {o.target[0], o.target[1], o.target[2]},
                          {o.up[0], o.up[1], o.up[2]}, o.fov_degrees * kDegrees);
  }
  if (auto camera = asset.camera(o.camera, o.time())) return *camera;
  // No camera in the file (e.g. Blender exports of a camera-less node): frame the
  // bounding box from +z, so the tool still renders something sensible.
  std::optional<SceneFrame> own;
  const SceneFrame& frame = given ? *given : own.emplace(asset, o.time());
  glm::vec3 centre = 0.5f * (frame.bounds_min + frame.bounds_max);
  glm::vec3 extent = frame.bounds_max - frame.bounds_min;
  float yfov = o.fov_degrees * kDegrees;
  float aspect = float(o.width()) / float(o.height());
  float half = 0.5f * std::max(extent.y, extent.x / aspect);
  float distance = half / std::tan(0.5f * yfov) + 0.5f * extent.z;
  glm::vec3 eye = centre + glm::vec3(0.0f, 0.0f, distance * 1.05f);
  warn(asset.path + ": has no camera; using one fitted to the scene bounds, looking down -z from (" +
       std::to_string(eye.x) + ", " + std::to_string(eye.y) + ", " + std::to_string(eye.z) +
       "); choose one with --eye/--target");
  return look_at_camera(eye, centre, {0.0f, 1.0f, 0.0f}, yfov);
}
}  // namespace

Camera resolve_camera(const SceneAsset& asset, const SceneFrame& frame, const ShotOptions& o) { return resolve(asset, &frame, o); }

std::uint64_t shot_state_key(const SceneAsset& asset, ShotOptions options, int frame) {
  options.frame = frame;
  return frame_state_key(asset, resolve(asset, nullptr, options), options.time());
}

}  // namespace icheat
