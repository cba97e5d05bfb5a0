// precompute-transport: the gather set of a shot, and per frame the compressed transport
// rows from view samples to gather samples (Hašan et al. 2006; DESIGN §3, §5).
#include <chrono>
#include <map>
#include <regex>

#include "core/cli.h"
#include "core/error.h"
#include "core/hash.h"
#include "io/container.h"
#include "sampling/gather.h"
#include "sampling/view_samples.h"
#include "scene/scene.h"
#include "scene/shot_options.h"
#include "transport/skip.h"
#include "transport/transport.h"

using namespace icheat;

namespace {

std::pair<std::size_t, std::size_t> parse_rows(const std::string& text) {
  static const std::regex pattern(R"(^([0-9]+):([0-9]+)$)");
  std::smatch m;
  if (!std::regex_match(text, m, pattern)) throw UsageError("--rows '" + text + "' is not FIRST:END (e.g. 0:1000)");
  std::size_t a = std::stoull(m[1]), b = std::stoull(m[2]);
  if (a >= b) throw UsageError("--rows '" + text + "' is empty (FIRST must be below END)");
  return {a, b};
}

nlohmann::json provenance(const Tool& tool, const SceneAsset& asset) {
  return {{"tool", tool.name()},
          {"version", toolchain_version()},
          {"scene", asset.path},
          {"scene_hash", hex64(asset.content_hash)},
          {"light_units", light_units_name(asset.light_units)}};
}

}  // namespace

int main(int argc, char** argv) {
  Tool tool("precompute-transport",
            "Make a shot's gather set (--make-gather), or one frame's compressed transport rows from a scene and its "
            "gather set, or merge row shards (--merge).");
  std::vector<std::string> inputs;
  std::string output, rows_text, state_keys;
  bool make_gather = false, merge = false;
  std::size_t gather_count = 16384;
  double cluster_normal_weight = kDefaultClusterNormalWeight;
  ShotOptions shot;
  LightUnits light_units = LightUnits::Spec;
  TransportOptions options;
  auto& app = tool.app();
  tool.add_inputs(inputs, "SCENE (--make-gather); SCENE SHOT.gather (rows); SHARD.transport... (--merge)");
  tool.add_output(output, "output file: a .gather or a .transport container (none with --state-keys)", false);
  app.add_flag("--make-gather", make_gather, "make the shot's gather set from SCENE (once per shot)");
  app.add_flag("--merge", merge, "combine row shards into the file a single run would write");
  app.add_option("--gather", gather_count, "gather samples m (with --make-gather)")
      ->check(CLI::Range(std::size_t(1), std::size_t(1) << 24))
      ->capture_default_str();
  app.add_option("--cluster-normal-weight", cluster_normal_weight,
                 "orientation weight of the gather cluster tree, in scene diagonals (with --make-gather; 0 = "
                 "purely spatial)")
      ->check(CLI::Range(0.0, 100.0))
      ->capture_default_str();
  app.add_option("--keep", options.keep, "wavelet coefficients kept per row (0 = all nonzero)")->capture_default_str();
  app.add_option("--near-field", options.near_field.radius,
                 "integrate the surfaces within this many gather spacings r_min of a view sample by rays sampled from "
                 "its BRDF instead of by the gather samples (0 = off: pairs closer than r_min bounded at r_min)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--near-field-rays", options.near_field.rays, "rays per view sample for --near-field")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--max-error", options.max_error,
                 "keep as few coefficients as meet this relative L2 error per row (instead of --keep)")
      ->check(CLI::Range(0.0, 1.0));
  SkipOptions skip;
  skip.error = kDefaultSkipError;
  app.add_option("--skip-error", skip.error,
                 "relative error budget for skipped rows: a row between computed lattice rows is interpolated from "
                 "them where they lie on its surface and their coarse Haar coefficients agree within this share, and "
                 "in the rows still computed a gather cluster farther than its radius / (3 E) is decided visible or "
                 "hidden by 4 probe rays where they agree; 0 computes every row and traces every pair (the bytes of a "
                 "run without skipping)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--state-keys", state_keys,
                 "print the state key of each of these frames (\"0-47\", \"0 5 9-12\") as FRAME KEY lines and write "
                 "nothing: a hash of the frame's camera and geometry, what its transport depends on besides the scene "
                 "file, gather set and options (not the lights); frames of equal keys have one transport, which "
                 "records the key (header state_key) and reads as any of them (--frame in the tools that read it)");
  RowEncoding encoding = RowEncoding::Packed;
  std::map<std::string, RowEncoding> encodings = {{"packed", RowEncoding::Packed}, {"float", RowEncoding::Float}};
  auto* encoding_option = app.add_option("--row-encoding", encoding,
                 "how rows are stored (with --merge: the shards' encoding unless given, so a converted file is the "
                 "bytes a run with this encoding writes): packed (each row over its own channel basis of rank 1-3, 16-bit indices and "
                 "half values: 4 bytes per coefficient of a rank-1 row; M <= 65536, else float) or float (32-bit "
                 "index and float RGB, 16 bytes, container 1.2's rows)")
      ->transform(CLI::CheckedTransformer(encodings, CLI::ignore_case))
      ->default_str("packed");
  PackOptions pack;
  app.add_option("--row-tolerance", pack.tolerance,
                 "packed rows: the relative L2 error per row and channel the encoding may add (a row that needs more "
                 "takes a higher rank)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--rows", rows_text, "compute only view-sample rows FIRST:END (a shard for --merge)");
  add_shot_options(app, shot);
  add_light_units_option(app, light_units);
  return tool.run(argc, argv, [&] {
    if (int(make_gather) + int(merge) + int(!state_keys.empty()) > 1)
      throw UsageError("--make-gather, --merge and --state-keys exclude each other");
    if (!state_keys.empty()) {
      if (inputs.size() != 1) throw UsageError("--state-keys takes one input, the scene");
      validate_shot_options(shot);
      std::vector<int> frames = parse_frame_list(state_keys);
      SceneAsset asset = SceneAsset::load(inputs[0], light_units);
      nlohmann::json keys = nlohmann::json::array();
      std::string text;
      for (int f : frames) {
        std::string key = hex64(shot_state_key(asset, shot, f));
        text += std::to_string(f) + " " + key + "\n";
        keys.push_back({{"frame", f}, {"state_key", key}});
      }
      if (!output.empty()) throw UsageError("--state-keys prints the keys and writes no file: no -o");
      if (tool.json()) tool.emit_json({{"state_keys", keys}});
      else std::fputs(text.c_str(), stdout);
      return;
    }
    auto start = std::chrono::steady_clock::now();
    if (output.empty()) throw UsageError("-o/--output is required (unless --state-keys)");
    if (merge) {
      std::vector<Container> shards;
      for (auto& path : inputs) shards.push_back(Container::open(path, "transport"));
      TransportFile merged = merge_transport_shards(shards);
      bool convert = encoding_option->count() > 0 && (encoding == RowEncoding::Packed) != merged.packed.has_value();
      if (merged.packed && !convert)
        write_transport_file(output, merged.views, *merged.packed, merged.header);
      else if (merged.packed)
        write_transport_file(output, merged.views, unpack_rows(*merged.packed), merged.header, RowEncoding::Float);
      else
        write_transport_file(output, merged.views, merged.rows, merged.header, convert ? encoding : RowEncoding::Float,
                             pack);
      tool.info("merged " + std::to_string(shards.size()) + " shards into " + output);
      tool.emit_json({{"output", output}, {"shards", shards.size()}, {"rows", merged.rows.rows()}});
      return;
    }
    if (make_gather) {
      if (inputs.size() != 1) throw UsageError("--make-gather takes one input, the scene");
      SceneAsset asset = SceneAsset::load(inputs[0], light_units);
      SceneFrame frame(asset, 0.0);
      GatherSet set = make_gather_set(frame, gather_count, tool.seed(), cluster_normal_weight);
      nlohmann::json header = provenance(tool, asset);
      header["command_line"] = tool.command_line();
      ContainerWriter w("gather", header);
      add_gather_sections(w, set);
      w.write(output);
      tool.info("wrote " + output + ": " + std::to_string(set.size()) + " gather samples over " +
                std::to_string(set.total_area) + " m², r_min " + std::to_string(set.r_min) + " m");
      tool.emit_json({{"output", output}, {"gather_count", set.size()}, {"total_area", set.total_area},
                      {"r_min", set.r_min}});
      return;
    }
    if (inputs.size() != 2) throw UsageError("rows need two inputs: SCENE SHOT.gather");
    validate_shot_options(shot);
    if (!rows_text.empty()) std::tie(options.row_begin, options.row_end) = parse_rows(rows_text);
    SceneAsset asset = SceneAsset::load(inputs[0], light_units);
    Container gather_file = Container::open(inputs[1], "gather");
    check_made_from_scene(gather_file, asset.content_hash, inputs[0], true);
    check_light_units(gather_file, light_units);
    GatherSet gather = read_gather_set(gather_file);
    SceneFrame frame(asset, shot.time());
    evaluate_gather_set(gather, frame);
    Camera camera = resolve_camera(asset, frame, shot);
    ViewSet views = trace_view_samples(frame, camera, shot.width(), shot.height());
    SkipStats skipped;
    SkippedTransport computed =
        compute_transport_skipping(frame, views, gather, options, skip, skipped,
                                   encoding == RowEncoding::Packed ? std::optional<PackOptions>(pack) : std::nullopt);
    const TransportRows& rows = computed.rows;
    nlohmann::json header = provenance(tool, asset);
    header[content_hash_key("gather")] = content_hash_hex(gather_file);
    // Without --rows and -o, so shards and a single run share one header (merge is exact).
    // --skip-error 0 is a run without skipping, and its file is the bytes of one: no option, no skip fields.
    header["command_line"] = skip.error > 0 ? tool.command_line_without({"--rows", "-o", "--output"})
                                            : tool.command_line_without({"--rows", "-o", "--output", "--skip-error"});
    header["camera"] = camera.name;
    header["camera_to_world"] = std::vector<float>(&camera.camera_to_world[0][0], &camera.camera_to_world[0][0] + 16);
    header["yfov"] = camera.yfov;
    header["frame"] = shot.frame;
    header["state_key"] = hex64(frame_state_key(asset, camera, shot.time()));
    header["fps"] = shot.fps;
    header["keep"] = options.keep;
    header["max_error"] = options.max_error;
    header["r_min"] = gather.r_min;
    if (near_field_radius(gather, options.near_field) > 0.0) {
      header["near_field_radius"] = near_field_radius(gather, options.near_field);
      header["near_field_rays"] = options.near_field.rays;
    }
    if (skip.error > 0) {
      header["skip_error"] = skip.error;
      header["skip_lattice"] = 1 << skip.levels;
      header["cluster_size_ratio"] = skip.cluster_ratio * skip.error;
      header["cluster_probes"] = skip.cluster_probes;
      header["cluster_min_samples"] = skip.cluster_min_samples;
      header["cluster_decisions_visible"] = skipped.clusters.visible;
      header["cluster_decisions_hidden"] = skipped.clusters.occluded;
      header["cluster_pairs_decided"] = skipped.clusters.pairs_decided;
      header["cluster_probe_rays"] = skipped.clusters.probe_rays;
    }
    if (encoding == RowEncoding::Packed && rows.haar_size > kPackedMaxHaarSize)
      tool.info("a basis of " + std::to_string(rows.haar_size) + " exceeds packed rows' 16-bit indices: float rows");
    if (computed.packed) {
      header["row_tolerance"] = pack.tolerance;
      write_transport_file(output, views, *computed.packed, header);
    } else {
      write_transport_file(output, views, rows, header, RowEncoding::Float);
    }
    double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    double pairs = double(rows.stats.pairs);
    double mean_error = 0;
    for (float e : rows.row_error) mean_error += e;
    mean_error /= std::max<std::size_t>(1, rows.row_error.size());
    tool.info("wrote " + output + ": " + std::to_string(rows.rows()) + " rows x " + std::to_string(gather.size()) +
              " gather samples, " + std::to_string(rows.coefficients()) + " coefficients, " +
              std::to_string(rows.stats.rays) + " rays (" + std::to_string(100.0 * double(rows.stats.rays) / std::max(pairs, 1.0)).substr(0, 5) +
              "% of pairs), " + std::to_string(skipped.interpolated) + " rows interpolated, mean row error " + std::to_string(mean_error) + ", " + std::to_string(seconds).substr(0, 6) + " s");
    tool.emit_json({{"output", output},
                    {"rows", rows.rows()},
                    {"gather_count", gather.size()},
                    {"coefficients", rows.coefficients()},
                    {"pairs", rows.stats.pairs},
                    {"rays", rows.stats.rays},
                    {"visible", rows.stats.visible},
                    {"mean_row_error", mean_error},
                    {"rows_computed", skip.error > 0 ? skipped.computed : rows.rows()},
                    {"rows_interpolated", skipped.interpolated},
                    {"refused_geometry", skipped.refused_geometry},
                    {"refused_agreement", skipped.refused_agreement},
                    {"cluster_decisions_visible", skipped.clusters.visible},
                    {"cluster_decisions_hidden", skipped.clusters.occluded},
                    {"cluster_pairs_decided", skipped.clusters.pairs_decided},
                    {"cluster_probe_rays", skipped.clusters.probe_rays},
                    {"thread_seconds_rows", rows.stats.seconds_rows},
                    {"thread_seconds_compress", rows.stats.seconds_compress},
                    {"seconds", seconds}});
  });
}
