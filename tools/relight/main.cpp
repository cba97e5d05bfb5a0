// relight: the fast preview of a frame, direct light times the sparse wavelet transport with an edit applied.
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iostream>
#include <map>

#include "core/cli.h"
#include "core/error.h"
#include "core/hash.h"
#include "core/stopwatch.h"
#include "image/relight_output.h"
#include "edit/shot_inputs.h"
#include "io/container.h"
#include "relight/relight.h"
#include "relight/serve.h"
#include "scene/shot_options.h"

using namespace icheat;

namespace {

nlohmann::json bandwidth_json(std::uint64_t coefficients, double bytes, double seconds) {
  double rate = seconds > 0 ? bytes / seconds : 0.0;
  return {{"coefficients_read", coefficients},
          {"bytes_read", bytes},
          {"seconds", seconds},
          {"bytes_per_second", rate}};
}

nlohmann::json timings_json(const RelightTimings& t) {
  return {{"direct", t.direct}, {"gather_radiance", t.gather}, {"bounces", t.bounces}, {"transform", t.transform},
          {"product", t.product}, {"edit_product", t.edit_product}, {"total", t.total()}};
}

double mean_error(const std::vector<float>& e) {
  double s = 0;
  for (float x : e) s += x;
  return e.empty() ? 0.0 : s / double(e.size());
}

}  // namespace

int main(int argc, char** argv) {
  Tool tool("relight",
            "Preview a frame from its transport: direct light at view and gather samples, optional gather-to-gather "
            "bounces, the sparse wavelet product with the transport rows and an edit's rows and vectors (DESIGN §4).");
  std::vector<std::string> inputs, light_texts;
  std::string output, png, edit_path, sweep_light, sweep_out;
  float exposure = 0.0f;
  RelightOptions options;
  LightUnits light_units = LightUnits::Spec;
  int sweep = 0;
  bool serve = false;
  SweepMode sweep_mode = SweepMode::Rotate;
  std::map<std::string, SweepMode> modes = {{"rotate", SweepMode::Rotate}, {"scale", SweepMode::Scale}};
  enum class RowFormat { Auto, Packed, Compact, Float };
  RowFormat row_format = RowFormat::Auto;
  std::map<std::string, RowFormat> formats = {
      {"auto", RowFormat::Auto}, {"packed", RowFormat::Packed}, {"compact", RowFormat::Compact}, {"float", RowFormat::Float}};
  auto& app = tool.app();
  tool.add_inputs(inputs, "SCENE SHOT.gather FRAME.transport");
  tool.add_output(output, "output EXR: beauty as R,G,B plus direct, indirect (unedited) and edited_indirect layers",
                  false);
  app.add_option("--edit", edit_path, "an edit to apply: EDIT.cedit (Haar rows) or EDIT.edit (sample-domain rows)");
  app.add_option("--png", png, "also write a tone-mapped sRGB PNG of the beauty layer");
  app.add_option("--exposure", exposure, "PNG exposure in stops")->capture_default_str();
  app.add_option("--light", light_texts,
                 "override a punctual light (world space; intensity in W/sr, or W/m² for a directional light, whatever "
                 "--light-units): NAME:intensity=X, NAME:color=R,G,B, NAME:position=X,Y,Z, "
                 "NAME:direction=X,Y,Z; repeatable, later ones win");
  add_light_units_option(app, light_units);
  int frame = kTransportFrame;
  add_transport_frame_option(app, frame);
  app.add_option("--bounces", options.bounces,
                 "gather-to-gather bounces on top of the transport's one indirect bounce (0: B(g) is direct light; "
                 "N matches render-final --max-bounces N+1; -1: until a bounce changes B(g) by under 1e-4 of it, "
                 "render-final's default unlimited path length)")
      ->check(CLI::Range(kConverged, kMaxBounces))
      ->capture_default_str();
  app.add_option("--gather-samples", options.gather_samples, "shadow rays to area lights per gather sample for B(g)")
      ->check(CLI::Range(0, 1 << 16))
      ->capture_default_str();
  app.add_option("--view-samples", options.view_samples, "shadow rays to area lights per view sample (direct layer)")
      ->check(CLI::Range(0, 1 << 16))
      ->capture_default_str();
  app.add_option("--edit-keep", options.edit_keep,
                 "wavelet coefficients kept per edit row E = D∘T + O: inputs (as many as the row's T and O hold "
                 "together, so a scale loses nothing), N, or 0 (every nonzero)")
      ->transform(CLI::Transformer(std::map<std::string, std::size_t>{{"inputs", kEditKeepInputs}}, CLI::ignore_case)
                      .description(""))
      ->type_name("inputs|UINT")
      ->default_str("inputs");
  app.add_option("--bounce-keep", options.bounce_keep,
                 "wavelet coefficients kept per row of the gather-to-gather transfer (0 = every nonzero)")
      ->capture_default_str();
  app.add_option("--bounce-cache", options.bounce_cache,
                 "file of the gather-to-gather transfer F: read when it was made for this scene, gather set, frame "
                 "and --bounce-keep, otherwise computed and written there for the next run")
      ->type_name("FILE");
  app.add_option("--row-format", row_format,
                 "rows as the products stream them: packed (as a packed transport stores them, read from the file "
                 "without decoding: 2 + 2*rank bytes per coefficient), compact (half-float RGB and a 16-bit index, 8 "
                 "bytes, made on load; M <= 65536), float (16 bytes, decoded on load) or auto (packed for a packed "
                 "transport, else compact); the rounding error of packed and compact rows is reported")
      ->transform(CLI::CheckedTransformer(formats, CLI::ignore_case))
      ->default_str("auto");
  app.add_option("--sweep", sweep, "animate one light over N frames and report frames per second")
      ->check(CLI::Range(0, 1 << 20));
  app.add_option("--sweep-light", sweep_light, "the punctual light to animate (default: the first)");
  app.add_option("--sweep-mode", sweep_mode, "rotate: its position about the vertical axis; scale: 0.1x to 2x")
      ->transform(CLI::CheckedTransformer(modes, CLI::ignore_case))
      ->default_str("rotate");
  app.add_option("--sweep-out", sweep_out, "write the sweep's frames as DIR/fNNNN.exr (default: only time them)");
  app.add_flag("--serve", serve,
               "one process, many frames: load the shot once, then read one JSON request per stdin line, "
               "{\"id\": ..., \"output\": \"f.exr\", \"light\": [\"NAME:intensity=X\", ...], \"edit\": \"k.cedit\" or null, "
               "\"png\": \"f.png\"} (only output required; lights apply after this command line's --light), and "
               "write one JSON reply line per request on stdout: {\"id\", \"ok\": true, \"output\", \"seconds\"} or "
               "{\"id\", \"ok\": false, \"code\": EXIT CODE, \"error\"}. A failed request leaves no output and the "
               "process goes on; the named edit stays loaded, its matrix update done once, until another is named; "
               "a served frame's bytes are those of the one-shot run with the same --edit, --light, -o and --png. "
               "End of input ends the process with exit 0");
  return tool.run(argc, argv, [&] {
    if (inputs.size() != 3) throw UsageError("needs three inputs: SCENE SHOT.gather FRAME.transport");
    if (serve && (!output.empty() || !png.empty() || !edit_path.empty() || sweep > 0 || tool.json()))
      throw UsageError("--serve takes -o, --png and --edit per request, on stdin; it cannot be combined with them, "
                       "--sweep or --json");
    if (output.empty() && sweep == 0 && !serve) throw UsageError("-o/--output is required (unless --sweep or --serve)");
    if (!png.empty() && output.empty()) throw UsageError("--png needs -o/--output");
    if (sweep == 0 && (!sweep_out.empty() || !sweep_light.empty()))
      throw UsageError("--sweep-out and --sweep-light need --sweep N");
    options.seed = tool.seed();
    std::vector<LightOverride> overrides;
    for (const auto& text : light_texts) overrides.push_back(parse_light_override(text));

    options.compact = row_format != RowFormat::Float;
    bool want_packed = row_format == RowFormat::Auto || row_format == RowFormat::Packed;
    auto start = Clock::now();
    ShotInputs in = load_shot_inputs(inputs[0], inputs[1], inputs[2], light_units, edit_path,
                                     want_packed ? TransportRead::Packed : TransportRead::Everything, frame);
    if (row_format == RowFormat::Packed && !in.transport.packed)
      throw InputError(inputs[2], "has float rows (row encoding float); --row-format packed needs a packed transport");
    SceneFrame& frame = *in.frame;
    apply_light_overrides(frame.lights, overrides, in.scene_path);
    std::size_t swept = 0;
    if (sweep > 0) {
      if (!sweep_light.empty()) swept = find_light(frame.lights, sweep_light, in.scene_path);
      else if (frame.lights.empty()) throw InputError(in.scene_path, "has no punctual light to sweep");
    }
    // DESIGN §4: lighting-dependent operations are recomputed when lighting changes; relight cannot, it can say so.
    if (in.edit && in.edit->header.value("lighting_dependent", false) && (!overrides.empty() || sweep > 0))
      warn(edit_path + ": has lighting-dependent operations derived under the scene's own lights; with --light or "
           "--sweep they are not recomputed (re-run apply-edit under the new lighting for the exact edit)");
    if (in.edit && in.edit->header.value("lighting_dependent", false) &&
        in.edit->header.value("bounces", 0) != options.bounces)
      warn(edit_path + ": its lighting-dependent operations were derived on B(g) with --bounces " +
           std::to_string(in.edit->header.value("bounces", 0)) + ", this preview shades with --bounces " +
           std::to_string(options.bounces) + " (re-run apply-edit with the same --bounces for the exact edit)");
    double load_seconds = seconds_since(start);

    // F depends on the geometry at the frame's time, the gather set and the keep, not on the lights or the camera.
    options.bounce_cache_key = gather_transfer_key(in.scene_hash, in.gather_hash, in.time, options.bounce_keep);
    const PackedRows* packed = want_packed && in.transport.packed ? &*in.transport.packed : nullptr;
    Relighter relighter(frame, in.gather, in.transport.views, in.transport.rows, in.edit ? &*in.edit : nullptr,
                        options, packed);
    const ViewSet& views = in.transport.views;
    if (serve) {
      RelightServer server(in, relighter, tool.name(), tool.command_line(), light_units, options, !overrides.empty(),
                           [&](const ServeRequest& r, const RelightImage& img, const nlohmann::json& metadata) {
                             write_relight_outputs(r.output, r.png, views, img, metadata, exposure);
                           });
      tool.info("loaded " + inputs[2] + " in " + std::to_string(load_seconds).substr(0, 5) +
                " s; serving requests from stdin");
      server.run(std::cin, std::cout);
      return;
    }
    RelightImage image = relighter.relight();
    const TransportRows& rows = in.transport.rows;
    nlohmann::json metadata = relight_metadata(in, tool.name(), tool.command_line(), light_units, options,
                                               in.edit ? edit_path : "", in.edit_hash, image.bounces);
    if (!output.empty()) write_relight_outputs(output, png, views, image, metadata, exposure);

    std::size_t n = views.samples.size();
    double per_row = n ? double(rows.coefficients()) / double(n) : 0.0;
    nlohmann::json summary = {{"output", output},
                              {"png", png},
                              {"width", views.width},
                              {"height", views.height},
                              {"view_samples", n},
                              {"gather_count", rows.gather_count},
                              {"haar_size", rows.haar_size},
                              {"coefficients_per_row", per_row},
                              {"mean_row_error", mean_error(rows.row_error)},
                              {"bounces", options.bounces},
                              {"bounces_run", image.bounces},
                              {"load_seconds", load_seconds},
                              {"transport_load_seconds", in.transport_seconds},
                              {"transport_bytes", in.transport_file ? in.transport_file->file_size() : 0},
                              {"timings", timings_json(image.timings)},
                              {"product", bandwidth_json(image.coefficients_read, image.bytes_read(), image.product_seconds())},
                              {"means", relight_image_means(image)}};
    std::string line = "relit " + std::to_string(n) + " view samples x " + std::to_string(rows.gather_count) +
                       " gather samples (" + std::to_string(per_row).substr(0, 6) + " coefficients per row) in " +
                       std::to_string(image.timings.total() * 1e3).substr(0, 6) + " ms";
    // The once-per-input costs beside the per-lighting ones, in one place.
    summary["timings"]["matrix_update"] = relighter.edit_prepare_seconds();
    summary["timings"]["gather_transfer"] = relighter.transfer_seconds();
    summary["row_format"] = packed ? "packed" : relighter.compact_transport() ? "compact" : "float";
    summary["coefficient_bytes"] = relighter.coefficient_bytes();
    if (packed) {
      std::vector<float> e(packed->encode_error.begin(), packed->encode_error.end());
      std::uint64_t ranks[4] = {0, 0, 0, 0};
      for (auto q : packed->rank) ++ranks[q & 3];
      summary["packed_row_error"] = {{"mean", mean_error(e)}, {"max", e.empty() ? 0.0f : *std::max_element(e.begin(), e.end())}};
      summary["packed_rows_by_rank"] = {ranks[1], ranks[2], ranks[3]};
    }
    if (const CompactRows* c = relighter.compact_transport())
      summary["compact_row_error"] = {{"mean", mean_error(c->row_error)},
                                      {"max", c->row_error.empty() ? 0.0f : *std::max_element(c->row_error.begin(), c->row_error.end())}};
    if (const EditUpdate* u = relighter.edit_update()) {
      double e_per_row = u->view_rows.empty() ? 0.0 : double(u->e.index.size()) / double(u->view_rows.size());
      summary["edit"] = {{"file", edit_path},
                         {"kind", in.edit->wavelet ? "cedit" : "edit"},
                         {"rows", u->view_rows.size()},
                         {"keep", options.edit_keep == kEditKeepInputs ? nlohmann::json("inputs")
                                                                        : nlohmann::json(options.edit_keep)},
                         {"coefficients_per_row", e_per_row},
                         {"mean_row_error", mean_error(u->e.row_error)},
                         {"matrix_update_seconds", relighter.edit_prepare_seconds()},
                         {"matrix_update_sparse_seconds", u->seconds},
                         {"matrix_update_rows_per_second", u->rows_per_second()}};
      line += "; matrix update of " + std::to_string(u->view_rows.size()) + " edited rows in " +
              std::to_string(u->seconds).substr(0, 6) + " s (" + std::to_string(u->rows_per_second()).substr(0, 8) +
              " rows/s)";
    } else if (in.edit) {
      summary["edit"] = {{"file", edit_path}, {"kind", in.edit->wavelet ? "cedit" : "edit"}, {"rows", 0}};
    }
    if (const TransportRows* f = relighter.gather_transfer())
      summary["gather_transfer"] = {{"seconds", relighter.transfer_seconds()},
                                    {"keep", options.bounce_keep},
                                    {"cache", options.bounce_cache},
                                    {"coefficients_per_row", double(f->index.size()) / double(std::max<std::size_t>(1, f->rows()))},
                                    {"mean_row_error", mean_error(f->row_error)}};
    if (!output.empty()) tool.info("wrote " + output + (png.empty() ? "" : " and " + png));
    tool.info(line);

    if (sweep > 0) {
      if (!sweep_out.empty()) {
        std::error_code ec;
        std::filesystem::create_directories(sweep_out, ec);
        if (ec) throw RuntimeError(sweep_out, "cannot create the directory: " + ec.message());
      }
      double write_seconds = 0;
      auto on_frame = [&](int f, const RelightImage& img) {
        if (sweep_out.empty()) return;
        auto t = Clock::now();
        char name[32];
        std::snprintf(name, sizeof name, "/f%04d.exr", f);
        nlohmann::json m = metadata;
        m["icheat:sweep_frame"] = f;
        write_relight_exr(sweep_out + name, views, img, m);
        write_seconds += seconds_since(t);
      };
      SweepStats s = run_sweep(relighter, swept, sweep_mode, sweep, on_frame);
      summary["sweep"] = {{"frames", s.frames},
                          {"light", frame.lights[swept].name},
                          {"mode", sweep_mode == SweepMode::Rotate ? "rotate" : "scale"},
                          {"seconds", s.seconds},
                          {"cpu_seconds", s.cpu_seconds},
                          {"timings", timings_json(s.timings)},
                          {"frames_per_second", s.frames_per_second()},
                          {"write_seconds", write_seconds},
                          {"product", bandwidth_json(s.coefficients_read, s.bytes_read, s.product_seconds)}};
      tool.info("sweep of '" + frame.lights[swept].name + "' over " + std::to_string(s.frames) + " frames: " +
                std::to_string(s.frames_per_second()).substr(0, 7) + " frames/s, sparse product at " +
                std::to_string(s.bandwidth() / 1e9).substr(0, 5) + " GB/s" +
                (sweep_out.empty() ? "" : ", frames in " + sweep_out));
    }
    tool.emit_json(summary);
  });
}
