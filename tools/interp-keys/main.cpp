// interp-keys: keyframe edits reprojected onto a frame's view samples and interpolated in time → the frame's cedit.
#include <map>

#include "core/cli.h"
#include "core/error.h"
#include "core/hash.h"
#include "core/stopwatch.h"
#include "edit/edit_file.h"
#include "edit/shot_inputs.h"
#include "io/container.h"
#include "render/interp_keys.h"
#include "scene/shot_options.h"

using namespace icheat;

int main(int argc, char** argv) {
  Tool tool("interp-keys",
            "Interpolate keyframe edits (.cedit, each recording its frame) for a frame of the same shot: each frame view "
            "sample is found in every key by surface location (same object, compatible normals, nearest key samples on "
            "the moving geometry), the keys' D and O Haar rows and view/gather vectors are blended in space and time, and "
            "each row is culled again to --keep. At a key's frame the result is that key's edit; before the first key "
            "or after the last the nearest key is used (clamped). View samples no key saw (disocclusion) take the "
            "rows of the keys that saw them, else none; they are counted in the header, on stderr and by "
            "`inspect --image disocclusion`.");
  std::vector<std::string> inputs;
  std::string output;
  InterpKeysOptions options;
  LightUnits light_units = LightUnits::Spec;
  auto& app = tool.app();
  tool.add_inputs(inputs, "SCENE SHOT.gather FRAME.transport KEY.cedit...");
  tool.add_output(output, "output compressed edit of the frame (.cedit)");
  app.add_option("--interp", options.interp,
                 "linear: between the two bracketing keys; smooth: Catmull-Rom over the four keys around them "
                 "(linear where one of them misses the sample)")
      ->transform(CLI::CheckedTransformer(
          std::map<std::string, KeyInterpolation>{{"linear", KeyInterpolation::Linear}, {"smooth", KeyInterpolation::Smooth}}))
      ->default_str("linear");
  app.add_option("--keep", options.keep, "coefficients kept per interpolated row of D and of O (0 = all nonzero)")
      ->capture_default_str();
  add_light_units_option(app, light_units);
  int frame = kTransportFrame;
  add_transport_frame_option(app, frame);
  return tool.run(argc, argv, [&] {
    if (inputs.size() < 4) throw UsageError("expected SCENE SHOT.gather FRAME.transport KEY.cedit...: at least one key");
    Clock::time_point start = Clock::now();
    // Keys' kinds first: a missing key or a file of another kind is reported before the shot is loaded.
    std::vector<Container> key_files;
    for (std::size_t k = 3; k < inputs.size(); ++k) key_files.push_back(Container::open(inputs[k], "cedit"));
    // The frame's view samples are all interp-keys needs of its transport.
    ShotInputs shot = load_shot_inputs(inputs[0], inputs[1], inputs[2], light_units, "", TransportRead::ViewsOnly, frame);
    const Container& gather_file = *shot.gather_file;
    std::vector<EditData> edits;
    std::vector<InterpKey> keys;
    edits.reserve(inputs.size() - 3);
    std::vector<std::string> key_hashes;
    bool lighting_dependent = false;
    for (std::size_t k = 3; k < inputs.size(); ++k) {
      const std::string& path = inputs[k];
      const Container& f = key_files[k - 3];
      check_made_from(f, "gather", gather_file, "was made for another gather set (keys of another shot)", true);
      check_made_from_scene(f, shot.asset.content_hash, inputs[0], false);
      const auto& frame = f.header().contains("frame") ? f.header()["frame"] : nlohmann::json();
      if (!frame.is_number_integer())
        throw InputError(path, "records no keyframe number (made by an older apply-edit): re-run apply-edit and compress-edits");
      edits.push_back(read_edit_file(f, "cedit"));
      keys.push_back({nullptr, frame.get<int>(), path});
      key_hashes.push_back(content_hash_hex(f));
      lighting_dependent = lighting_dependent || edits.back().header.value("lighting_dependent", false);
    }
    for (std::size_t k = 0; k < keys.size(); ++k) keys[k].edit = &edits[k];
    double seconds_load = seconds_since(start);
    nlohmann::json report;
    EditData out = interpolate_keys(*shot.frame, shot.gather, shot.transport.views, shot.frame_number, keys, options, report);
    out.header["tool"] = tool.name();
    out.header["version"] = toolchain_version();
    out.header["command_line"] = tool.command_line();
    out.header["scene"] = inputs[0];
    out.header["scene_hash"] = shot.scene_hash;
    out.header[content_hash_key("gather")] = shot.gather_hash;
    out.header[content_hash_key("transport")] = shot.transport_hash;
    out.header["frame"] = shot.frame_number;
    out.header["lighting_dependent"] = lighting_dependent;
    nlohmann::json header_report = report;
    header_report.erase("seconds");  // the header holds what the file is: equal inputs, equal bytes
    for (std::size_t k = 0; k < keys.size(); ++k)
      header_report["key_files"].push_back({{"key", keys[k].path}, {"frame", keys[k].frame}, {"cedit_content_hash", key_hashes[k]}});
    out.header["interpolation"] = header_report;
    out.header["keep"] = options.keep;
    Clock::time_point write_start = Clock::now();
    write_edit_file(output, out);
    double seconds_write = seconds_since(write_start);
    std::size_t partial = report["disoccluded_in_some_keys"], none = report["disoccluded_in_all_keys"];
    tool.info("wrote " + output + ": frame " + std::to_string(shot.frame_number) + ", " + std::to_string(out.rows.size()) +
              " rows, max row error " + std::to_string(report["max_row_error"].get<double>()) + "; disoccluded: " +
              std::to_string(partial) + " view samples missing in some key (rows from the others), " +
              std::to_string(none) + " in every key (no edit)");
    report["output"] = output;
    // The split of the wall time: reading and checking the inputs, the interpolation ("seconds"), writing.
    report["seconds_load"] = seconds_load;
    report["seconds_write"] = seconds_write;
    tool.emit_json(report);
  });
}
