// render-final: renders a frame of a glTF scene (reference path tracer, final gathering or direct preview).
#include <chrono>
#include <map>
#include <memory>
#include <optional>

#include "core/cli.h"
#include "core/error.h"
#include "core/hash.h"
#include "core/stopwatch.h"
#include "edit/edit_file.h"
#include "io/container.h"
#include "render/edit_field.h"
#include "render/final_gather.h"
#include "image/render_output.h"
#include "render/render.h"
#include "scene/scene.h"
#include "scene/shot_options.h"

using namespace icheat;

int main(int argc, char** argv) {
  Tool tool("render-final", "Render a frame of a glTF scene to a linear EXR (and optionally a PNG preview).");
  std::string scene_path, output, png, gather_path, edit_path;
  int gather_paths = 16;  // the offset term sums O∘B over many samples: their noise averages out
  ShotOptions shot;
  LightUnits light_units = LightUnits::Spec;
  RenderOptions options;
  float exposure = 0.0f;
  std::map<std::string, Integrator> integrators = {
      {"path", Integrator::Path}, {"fg", Integrator::FinalGather}, {"direct", Integrator::Direct}};
  auto& app = tool.app();
  tool.add_input(scene_path, "scene (.gltf or .glb)");
  tool.add_output(output, "output EXR: beauty as R,G,B plus direct, indirect, albedo, normal and depth layers");
  app.add_option("--png", png, "also write a tone-mapped sRGB PNG preview of the beauty layer");
  app.add_option("--exposure", exposure, "PNG exposure in stops")->capture_default_str();
  app.add_option("--integrator", options.integrator,
                 "path: unbiased path tracer (NEE + MIS); fg: final gathering over a photon map with an irradiance "
                 "cache (production); direct: direct light at pixel centres")
      ->transform(CLI::CheckedTransformer(integrators, CLI::ignore_case))
      ->default_str("path");
  app.add_option("--spp", options.spp,
                 "samples per pixel (fg: camera samples, each with its direct light and cache lookup; direct: shadow "
                 "rays to area lights per pixel)")
      ->check(CLI::Range(1, 1 << 20))
      ->capture_default_str();
  std::map<std::string, bool> pixel_samplings = {{"box", false}, {"centre", true}};
  app.add_option("--pixel-sampling", options.pixel_centre,
                 "path: box = camera samples stratified over the pixel; centre = every camera sample through the pixel "
                 "centre, the point relight's view sample is (pixel-by-pixel comparisons with the preview, silhouettes "
                 "included)")
      ->transform(CLI::CheckedTransformer(pixel_samplings, CLI::ignore_case))
      ->default_str("box");
  app.add_option("--max-bounces", options.max_bounces,
                 "indirect bounces: 0 = direct light only, 1 = one indirect bounce, -1 = unlimited")
      ->check(CLI::Range(-1, 1000))
      ->capture_default_str();
  app.add_option("--gather", gather_path, "the shot's gather set (needed by --edit)");
  app.add_option("--edit", edit_path,
                 "apply this edit (.edit or .cedit, made with --gather) to the indirect light (path or fg integrator); "
                 "adds the edit_effect layer (edited minus unedited indirect, same paths)");
  app.add_option("--gather-paths", gather_paths, "paths per gather sample for B(g) of the edit's offset term")
      ->check(CLI::Range(1, 1 << 16))
      ->capture_default_str();
  auto& f = options.fg;
  app.add_option("--fg-rays", f.rays, "fg: gather rays per irradiance record (cosine-stratified)")
      ->check(CLI::Range(8, 1 << 16))
      ->capture_default_str();
  app.add_option("--fg-glossy-rays", f.glossy_rays, "fg: gather rays per pixel for the glossy lobe of glossy materials")
      ->check(CLI::Range(1, 1 << 16))
      ->capture_default_str();
  app.add_option("--fg-light-samples", f.light_samples,
                 "fg: area-light samples per camera sample, stratified over the pixel's spp x light samples")
      ->check(CLI::Range(1, 1 << 12))
      ->capture_default_str();
  app.add_option("--fg-emission-samples", f.emission_samples,
                 "fg: camera rays per camera sample for the light seen directly (emission only, traced only in pixels an emitter's screen box reaches; 1 = the shaded samples')")
      ->check(CLI::Range(1, 1 << 12))
      ->capture_default_str();
  app.add_option("--fg-photons", f.photons, "fg: photons emitted into the global photon map")
      ->check(CLI::Range(std::size_t(1), std::size_t(1) << 30))
      ->capture_default_str();
  app.add_option("--fg-photon-k", f.photon_k, "fg: nearest photons per density estimate")
      ->check(CLI::Range(1, 512))
      ->capture_default_str();
  app.add_option("--fg-accuracy", f.accuracy, "fg: record radius as a fraction of its gather rays' harmonic mean distance")
      ->check(CLI::Range(0.01f, 10.0f))
      ->capture_default_str();
  app.add_option("--fg-min-spacing", f.min_spacing, "fg: smallest record radius, pixels")
      ->check(CLI::Range(0.5f, 1024.0f))
      ->capture_default_str();
  app.add_option("--fg-max-spacing", f.max_spacing, "fg: largest record radius, pixels")
      ->check(CLI::Range(0.5f, 1024.0f))
      ->capture_default_str();
  add_shot_options(app, shot);
  add_light_units_option(app, light_units);
  return tool.run(argc, argv, [&] {
    validate_shot_options(shot);
    if (!edit_path.empty() && gather_path.empty())
      throw UsageError("--edit needs --gather SHOT.gather: the gather set the edit was made with");
    if (edit_path.empty() && !gather_path.empty()) throw UsageError("--gather is used only with --edit EDIT.cedit");
    if (!edit_path.empty() && options.integrator == Integrator::Direct)
      throw UsageError("--edit applies to indirect light: use --integrator path or fg");
    if (options.pixel_centre && options.integrator != Integrator::Path)
      throw UsageError("--pixel-sampling centre applies to --integrator path (direct already samples pixel centres)");
    if (options.fg.min_spacing > options.fg.max_spacing)
      throw UsageError("--fg-min-spacing must not exceed --fg-max-spacing");
    options.seed = tool.seed();
    auto start = std::chrono::steady_clock::now();
    double cpu_start = process_cpu_seconds();
    // Kinds and versions before the scene loads.
    std::optional<Container> gather_file, edit_file;
    if (!edit_path.empty()) {
      gather_file.emplace(Container::open(gather_path, "gather"));
      edit_file.emplace(Container::open(edit_path));
      if (edit_file->kind() != "edit" && edit_file->kind() != "cedit")
        throw InputError(edit_path, "is of kind '" + edit_file->kind() + "', expected kind 'edit' or 'cedit'");
    }
    SceneAsset asset = SceneAsset::load(scene_path, light_units);
    SceneFrame frame(asset, shot.time());
    Camera camera = resolve_camera(asset, frame, shot);
    std::optional<GatherSet> gather;
    std::optional<EditData> edit;
    std::unique_ptr<EditField> field;
    // Final gathering's photon map, built once: the frame and B(g) of an edit's offset term use it.
    std::unique_ptr<PhotonMap> photons;
    double photon_seconds = 0;
    if (options.integrator == Integrator::FinalGather) {
      auto t = std::chrono::steady_clock::now();
      photons = std::make_unique<PhotonMap>(frame, photon_map_options(options));
      photon_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
      options.photons = photons.get();
    }
    if (edit_file) {
      check_made_from_scene(*gather_file, asset.content_hash, scene_path, true);
      check_light_units(*gather_file, light_units);
      check_made_from_scene(*edit_file, asset.content_hash, scene_path, true);
      check_made_from(*edit_file, "gather", *gather_file, "was made for another gather set", true);
      edit = read_edit_file(*edit_file);
      if (edit->views.empty())
        throw InputError(edit_path, "carries no view samples (written by container " +
                                        std::to_string(edit_file->version_major()) + "." +
                                        std::to_string(edit_file->version_minor()) +
                                        ", before 1.2): re-run apply-edit and compress-edits to make it applicable "
                                        "by render-final");
      gather = read_gather_set(*gather_file);
      if (edit->gather_count != gather->size())
        throw InputError(edit_path, "was made for " + std::to_string(edit->gather_count) + " gather samples, " +
                                        gather_path + " has " + std::to_string(gather->size()));
      evaluate_gather_set(*gather, frame);
      field = std::make_unique<EditField>(frame, *gather, *edit, edit_path);
      if (field->has_offset_rows())
        field->set_gather_radiance(photons ? gather_final_gather_radiance(frame, *gather, options, *photons, gather_paths)
                                           : gather_path_radiance(frame, *gather, options, gather_paths));
      options.edit = field.get();
    }
    RenderResult result = render(frame, camera, shot.width(), shot.height(), options);
    result.fg.photon_seconds = photon_seconds;
    double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    double cpu_seconds = process_cpu_seconds() - cpu_start;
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
    if (options.pixel_centre) metadata["icheat:pixel_sampling"] = "centre";
    if (options.integrator == Integrator::FinalGather) {
      metadata["icheat:integrator"] = "fg";
      metadata["icheat:fg_rays"] = f.rays;
      metadata["icheat:fg_glossy_rays"] = f.glossy_rays;
      metadata["icheat:fg_light_samples"] = f.light_samples;
      metadata["icheat:fg_emission_samples"] = f.emission_samples;
      metadata["icheat:fg_photons"] = f.photons;
      metadata["icheat:fg_photon_k"] = f.photon_k;
      metadata["icheat:fg_accuracy"] = f.accuracy;
      metadata["icheat:fg_spacing"] = std::to_string(f.min_spacing) + "-" + std::to_string(f.max_spacing);
    }
    if (edit_file) {
      metadata["icheat:edit"] = edit_path;
      metadata["icheat:edit_hash"] = content_hash_hex(*edit_file);
      metadata["icheat:gather"] = gather_path;
      metadata["icheat:gather_hash"] = content_hash_hex(*gather_file);
    }
    write_render_exr(output, result, metadata);
    if (!png.empty()) write_render_png(png, result, exposure);
    tool.info("wrote " + output + (png.empty() ? "" : " and " + png) + " (" + std::to_string(result.width) + "x" +
              std::to_string(result.height) + ", " + std::to_string(options.spp) + " spp, " +
              std::to_string(seconds).substr(0, 5) + " s)");
    nlohmann::json json = {{"output", output},
                    {"png", png},
                    {"width", result.width},
                    {"height", result.height},
                    {"spp", options.spp},
                    {"seconds", seconds},
                    {"cpu_seconds", cpu_seconds},
                    {"nonfinite_samples", result.nonfinite_samples},
                    {"triangles", frame.triangles.size()}};
    if (options.integrator == Integrator::FinalGather) {
      const FinalGatherStats& st = result.fg;
      json["fg"] = {{"photon_seconds", st.photon_seconds},   {"cache_seconds", st.cache_seconds},
                    {"gather_seconds", st.gather_seconds},   {"photons", st.photons},
                    {"records", st.records},                 {"record_gathers", st.record_gathers},
                    {"fallback_gathers", st.fallback_gathers}, {"photon_map_bytes", st.photon_bytes},
                    {"cache_bytes", st.cache_bytes}};
    }
    tool.emit_json(json);
  });
}
