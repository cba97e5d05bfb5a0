// render-final: renders a frame of a glTF scene (reference path tracer or direct preview).
#include <chrono>
#include <map>

#include "core/cli.h"
#include "core/error.h"
#include "core/hash.h"
#include "image/render_output.h"
#include "render/render.h"
#include "scene/scene.h"
#include "scene/shot_options.h"

using namespace icheat;

int main(int argc, char** argv) {
  Tool tool("render-final", "Render a frame of a glTF scene to a linear EXR (and optionally a PNG preview).");
  std::string scene_path, output, png;
  ShotOptions shot;
  LightUnits light_units = LightUnits::Spec;
  RenderOptions options;
  float exposure = 0.0f;
  std::map<std::string, Integrator> integrators = {{"path", Integrator::Path}, {"direct", Integrator::Direct}};
  auto& app = tool.app();
  tool.add_input(scene_path, "scene (.gltf or .glb)");
  tool.add_output(output, "output EXR: beauty as R,G,B plus direct, indirect, albedo, normal and depth layers");
  app.add_option("--png", png, "also write a tone-mapped sRGB PNG preview of the beauty layer");
  app.add_option("--exposure", exposure, "PNG exposure in stops")->capture_default_str();
  app.add_option("--integrator", options.integrator,
                 "path: unbiased path tracer (NEE + MIS); direct: direct light at pixel centres")
      ->transform(CLI::CheckedTransformer(integrators, CLI::ignore_case))
      ->default_str("path");
  app.add_option("--spp", options.spp, "samples per pixel (direct: shadow rays to area lights per pixel)")
      ->check(CLI::Range(1, 1 << 20))
      ->capture_default_str();
  app.add_option("--max-bounces", options.max_bounces,
                 "indirect bounces: 0 = direct light only, 1 = one indirect bounce, -1 = unlimited")
      ->check(CLI::Range(-1, 1000))
      ->capture_default_str();
  add_shot_options(app, shot);
  add_light_units_option(app, light_units);
  return tool.run(argc, argv, [&] {
    validate_shot_options(shot);
    options.seed = tool.seed();
    auto start = std::chrono::steady_clock::now();
    SceneAsset asset = SceneAsset::load(scene_path, light_units);
    SceneFrame frame(asset, shot.time());
    Camera camera = resolve_camera(asset, frame, shot);
    RenderResult result = render(frame, camera, shot.width(), shot.height(), options);
    double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (result.nonfinite_samples)
      warn(std::to_string(result.nonfinite_samples) + " non-finite path samples were dropped (not written)");
    nlohmann::json metadata = {{"icheat:tool", tool.name()},
                               {"icheat:version", toolchain_version()},
                               {"icheat:command_line", tool.command_line()},
                               {"icheat:scene", scene_path},
                               {"icheat:scene_hash", hex64(asset.content_hash)},
                               {"icheat:light_units", light_units_name(light_units)},
                               {"icheat:camera", camera.name},
                               {"icheat:frame", shot.frame},
                               {"icheat:spp", options.spp},
                               {"icheat:max_bounces", options.max_bounces},
                               {"icheat:seed", std::to_string(options.seed)}};
    write_render_exr(output, result, metadata);
    if (!png.empty()) write_render_png(png, result, exposure);
    tool.info("wrote " + output + (png.empty() ? "" : " and " + png) + " (" + std::to_string(result.width) + "x" +
              std::to_string(result.height) + ", " + std::to_string(options.spp) + " spp, " +
              std::to_string(seconds).substr(0, 5) + " s)");
    tool.emit_json({{"output", output},
                    {"png", png},
                    {"width", result.width},
                    {"height", result.height},
                    {"spp", options.spp},
                    {"seconds", seconds},
                    {"nonfinite_samples", result.nonfinite_samples},
                    {"triangles", frame.triangles.size()}});
  });
}
