// apply-edit: an edit specification applied to a keyframe's transport → raw edit file.
#include "core/cli.h"
#include "core/error.h"
#include "core/hash.h"
#include "io/container.h"
#include "edit/apply.h"
#include "edit/shot_inputs.h"
#include "image/image_compare.h"
#include "relight/gather_transfer.h"
#include "scene/shot_options.h"

using namespace icheat;

int main(int argc, char** argv) {
  Tool tool("apply-edit",
            "Apply an edit specification (JSON) to a keyframe: scene + gather set + transport -> raw edit "
            "(D = S-1 and O per edited pair, plus view and gather vectors).");
  std::vector<std::string> inputs;
  std::string output;
  int light_samples = 16, bounces = kConverged;
  std::size_t bounce_keep = 256;
  LightUnits light_units = LightUnits::Spec;
  auto& app = tool.app();
  tool.add_inputs(inputs, "SCENE SHOT.gather FRAME.transport SPEC.json");
  tool.add_output(output, "output raw edit file (.edit)");
  app.add_option("--light-samples", light_samples, "shadow rays per gather sample for B(g) (lighting-dependent edits)")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  app.add_option("--bounces", bounces,
                 "gather-to-gather bounces of the B(g) lighting-dependent edits are derived on, as relight's --bounces "
                 "(-1: until converged, relight's default), so the edit is exact for the light the preview shows")
      ->check(CLI::Range(kConverged, kMaxBounces))
      ->capture_default_str();
  app.add_option("--bounce-keep", bounce_keep, "coefficients per row of the gather-to-gather transfer, as relight's")
      ->capture_default_str();
  std::string bounce_cache;
  app.add_option("--bounce-cache", bounce_cache,
                 "file of the gather-to-gather transfer F, as relight's: read when it was made for this scene, gather "
                 "set, frame and --bounce-keep, otherwise computed and written there for the next run")
      ->type_name("FILE");
  add_light_units_option(app, light_units);
  int frame = kTransportFrame;
  add_transport_frame_option(app, frame);
  return tool.run(argc, argv, [&] {
    if (inputs.size() != 4) throw UsageError("expected 4 inputs: SCENE SHOT.gather FRAME.transport SPEC.json");
    EditSpec spec = parse_edit_spec(inputs[3]);
    ShotInputs shot = load_shot_inputs(inputs[0], inputs[1], inputs[2], light_units, "", TransportRead::Everything, frame);
    // B(g) as relight forms it (direct light, same samples and seed, then the same bounces), so an hsv or gamma
    // edit is derived on the light it is shown on; other operations read no B and skip the transfer.
    std::vector<glm::vec3> b = gather_direct_radiance(*shot.frame, shot.gather, light_samples, tool.seed());
    int bounces_run = 0;
    if (bounces != 0 && spec.lighting_dependent()) {
      GatherBounces::Result r =
          GatherBounces::cached(*shot.frame, shot.gather, bounce_keep, true, bounce_cache,
                                gather_transfer_key(shot.scene_hash, shot.gather_hash, shot.time, bounce_keep))
              .iterate(b, bounces);
      b = std::move(r.b);
      bounces_run = r.bounces;
    }
    ApplyInputs in{shot.asset, *shot.frame, shot.camera, shot.gather, shot.transport.views, std::move(b), inputs[3],
                   read_image};
    ApplyReport report;
    EditData edit = apply_edit_spec(spec, in, report);
    edit.header["tool"] = tool.name();
    edit.header["version"] = toolchain_version();
    edit.header["command_line"] = tool.command_line();
    edit.header["scene"] = inputs[0];
    edit.header["scene_hash"] = hex64(shot.asset.content_hash);
    edit.header[content_hash_key("gather")] = shot.gather_hash;
    edit.header[content_hash_key("transport")] = shot.transport_hash;
    edit.header["frame"] = shot.frame_number;  // a keyframe for interp-keys
    edit.header["spec"] = inputs[3];
    edit.header["spec_hash"] = hex64(hash_file(inputs[3]));
    edit.header["report"] = report.to_json();
    if (edit.header["lighting_dependent"].get<bool>()) {
      edit.header["lighting_hash"] = hex64(hash_bytes(in.b.data(), in.b.size() * sizeof(glm::vec3)));
      edit.header["bounces"] = bounces;
      edit.header["bounces_run"] = bounces_run;
    }
    edit.haar_size = shot.transport.rows.haar_size;
    edit.views = edit_view_samples(shot.transport.views);
    write_edit_file(output, edit);
    auto summary = report.to_json();
    tool.info("wrote " + output + ": " + std::to_string(edit.rows.size()) + " edited rows, " +
              std::to_string(edit.d.index.size()) + " edited pairs" +
              (report.unrepresentable_pairs ? ", " + std::to_string(report.unrepresentable_pairs) +
                                                  " pair channels not representable (" +
                                                  std::to_string(100 * summary["unrepresentable_fraction"].get<double>()) +
                                                  "% of the requested change; black source channels)"
                                            : ""));
    if (report.unrepresentable_pairs)
      warn("part of the edit cannot be expressed by any per-channel transport (black source channels): " +
           std::to_string(report.unrepresentable_pairs) + " pair channels; worst pixels listed in the file's report");
    summary["output"] = output;
    summary["edited_rows"] = edit.rows.size();
    tool.emit_json(summary);
  });
}
