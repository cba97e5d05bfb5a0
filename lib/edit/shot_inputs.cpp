// The one loader of a frame's shot files and its belongs-together checks.
#include "edit/shot_inputs.h"

#include "core/stopwatch.h"

#include <filesystem>
#include <stdexcept>

#include "core/error.h"
#include "core/hash.h"
#include "io/container.h"
#include "scene/shot_options.h"
#include "wavelet/haar.h"

namespace icheat {
namespace {

// The shot camera a transport was traced with, as precompute-transport records it.
Camera recorded_camera(const Container& transport) {
  Camera camera;
  auto m = transport.header_field("camera_to_world").get<std::vector<float>>();
  if (m.size() != 16) throw InputError(transport.path(), "header camera_to_world needs 16 numbers");
  for (int k = 0; k < 16; ++k) camera.camera_to_world[k / 4][k % 4] = m[std::size_t(k)];
  camera.yfov = transport.header_field("yfov").get<float>();
  camera.name = transport.header_field("camera").get<std::string>();
  return camera;
}

Container open_edit_file(const std::string& edit_path) {
  std::error_code ec;
  if (!std::filesystem::exists(edit_path, ec)) throw InputError(edit_path, "no such file");
  Container f = Container::open(edit_path);
  if (f.kind() != "edit" && f.kind() != "cedit")
    throw InputError(edit_path, "is of kind '" + f.kind() + "', expected kind 'edit' or 'cedit'");
  return f;
}

// The edit's belongs-together checks against the loaded shot (DESIGN §6).
ShotEdit checked_shot_edit(const ShotInputs& in, const Container& f) {
  const std::string& edit_path = f.path();
  const Container& transport_file = *in.transport_file;
  const TransportRows& rows = in.transport.rows;
  const std::string& transport_path = in.transport_path;
  std::size_t n = in.transport.views.samples.size();
  check_made_from(f, "transport", transport_file, "was made for another transport", false);
  check_made_from(f, "gather", *in.gather_file, "was made for another gather set", false);
  check_made_from_scene(f, in.asset.content_hash, in.scene_path, false);
  EditData e = read_edit_file(f);
  if (e.view_count != n)
    throw InputError(edit_path, "was made for " + std::to_string(e.view_count) + " view samples, " + transport_path +
                                    " has " + std::to_string(n));
  if (e.gather_count != rows.gather_count || e.haar_size != rows.haar_size)
    throw InputError(edit_path, "was made for " + std::to_string(e.gather_count) + " gather samples (basis " +
                                    std::to_string(e.haar_size) + "), " + transport_path + " has " +
                                    std::to_string(rows.gather_count) + " (basis " + std::to_string(rows.haar_size) +
                                    ")");
  const ViewSet& views = in.transport.views;
  if (e.width != views.width || e.height != views.height)
    throw InputError(edit_path, "was made for a " + std::to_string(e.width) + "x" + std::to_string(e.height) +
                                    " image, " + transport_path + " is " + std::to_string(views.width) + "x" +
                                    std::to_string(views.height));
  for (std::size_t r = 0; r < e.rows.size(); ++r)
    if (r < e.pixels.size() && e.pixels[r] != views.samples[e.rows[r]].pixel)
      throw InputError(edit_path, "edited row " + std::to_string(e.rows[r]) + " is pixel " +
                                      std::to_string(e.pixels[r]) + ", in " + transport_path + " it is pixel " +
                                      std::to_string(views.samples[e.rows[r]].pixel) + " (another view set)");
  return {std::move(e), content_hash_hex(f)};
}

}  // namespace

ShotEdit load_shot_edit(const ShotInputs& in, const std::string& edit_path) {
  if (!in.gather_file || !in.transport_file) throw std::logic_error("load_shot_edit: the shot inputs are not loaded");
  return checked_shot_edit(in, open_edit_file(edit_path));
}


ShotInputs load_shot_inputs(const std::string& scene_path, const std::string& gather_path,
                            const std::string& transport_path, LightUnits light_units,
                            const std::string& edit_path, TransportRead read, int frame_number) {
  ShotInputs in;
  in.scene_path = scene_path;
  in.gather_path = gather_path;
  in.transport_path = transport_path;
  in.edit_path = edit_path;
  // Kinds first: a .gather passed as the transport is "the wrong kind", not "another gather set".
  Container gather_file = Container::open(gather_path, "gather");
  auto transport_start = Clock::now();
  Container transport_file = Container::open(transport_path, "transport");
  in.transport_seconds = seconds_since(transport_start);
  std::optional<Container> edit_file;
  if (!edit_path.empty()) edit_file.emplace(open_edit_file(edit_path));
  in.asset = SceneAsset::load(scene_path, light_units);
  in.scene_hash = hex64(in.asset.content_hash);
  in.gather_hash = content_hash_hex(gather_file);
  in.transport_hash = content_hash_hex(transport_file);

  check_made_from_scene(gather_file, in.asset.content_hash, scene_path, true);
  check_made_from_scene(transport_file, in.asset.content_hash, scene_path, false);
  check_made_from(transport_file, "gather", gather_file, "was made with another gather set", true);
  check_light_units(gather_file, light_units);
  check_light_units(transport_file, light_units);

  in.gather = read_gather_set(gather_file);
  transport_start = Clock::now();
  in.transport = read_transport_file(transport_file, read);
  in.transport_seconds += seconds_since(transport_start);
  const TransportRows& rows = in.transport.rows;
  std::size_t n = in.transport.views.samples.size();
  if (read != TransportRead::ViewsOnly) {
    if (rows.row_begin != 0 || rows.rows() != n)
      throw InputError(transport_path, "holds rows " + std::to_string(rows.row_begin) + ":" +
                                           std::to_string(rows.row_begin + rows.rows()) + " of " + std::to_string(n) +
                                           " only (a shard); merge the shards first");
    if (rows.gather_count != in.gather.size() || rows.haar_size != haar_size(in.gather.size()))
      throw InputError(transport_path, "has " + std::to_string(rows.gather_count) + " gather columns, " + gather_path +
                                           " has " + std::to_string(in.gather.size()) + " samples");
  } else if (!edit_path.empty()) {
    throw std::logic_error("load_shot_inputs: an edit is checked against the transport's rows, which ViewsOnly skips");
  }
  const auto& frame = transport_file.header_field("frame");
  const auto& fps = transport_file.header_field("fps");
  if (!frame.is_number_integer() || !fps.is_number() || !(fps.get<double>() > 0))
    throw InputError(transport_path, "header 'frame' / 'fps' are not an integer frame and a positive rate");
  in.frame_number = frame.get<int>();
  in.camera = recorded_camera(transport_file);
  if (frame_number != kTransportFrame && frame_number != in.frame_number) {
    // Another frame of the shot reads this transport only if its camera and geometry are the transport's.
    const std::string at = "frame " + std::to_string(frame_number);
    if (!transport_file.header().contains("state_key") || !transport_file.header()["state_key"].is_string())
      throw InputError(transport_path, "is frame " + std::to_string(in.frame_number) +
                                           "'s and records no state_key, so it cannot be read as " + at +
                                           " (re-run precompute-transport)");
    std::string recorded = transport_file.header_field("state_key").get<std::string>();
    double time = double(frame_number) / fps.get<double>();
    std::string key = hex64(frame_state_key(in.asset, camera_at(in.asset, in.camera, time), time));
    if (key != recorded)
      throw InputError(transport_path, "is frame " + std::to_string(in.frame_number) + "'s (state key " + recorded +
                                           "); " + at + " has another camera or geometry (state key " + key +
                                           "), so it needs its own transport");
    in.frame_number = frame_number;  // equal keys: the recorded camera is this frame's too
  }
  in.time = double(in.frame_number) / fps.get<double>();
  in.frame = std::make_unique<SceneFrame>(in.asset, in.time);
  evaluate_gather_set(in.gather, *in.frame);
  restore_view_surfaces(in.transport.views, *in.frame, transport_path);

  in.gather_file.emplace(std::move(gather_file));
  in.transport_file.emplace(std::move(transport_file));
  if (!edit_path.empty()) {
    ShotEdit e = checked_shot_edit(in, *edit_file);
    in.edit = std::move(e.data);
    in.edit_hash = std::move(e.hash);
  }
  return in;
}

}  // namespace icheat
