// The one loader of a frame's shot files — scene, gather set, transport and optionally an
// edit — with every check that they belong together (DESIGN §6), for the tools that read
// them (apply-edit, relight).
#pragma once

#include <memory>
#include <optional>
#include <string>

#include "edit/edit_file.h"
#include "io/container.h"
#include "sampling/gather.h"
#include "scene/scene.h"
#include "transport/transport.h"

namespace icheat {

struct ShotInputs {
  SceneAsset asset;
  std::unique_ptr<SceneFrame> frame;  // at the transport's time, the scene's own lights
  GatherSet gather;                   // evaluated at `frame`
  TransportFile transport;            // all rows of the frame (none when read ViewsOnly); view surfaces restored on `frame`
  Camera camera;                      // the transport's shot camera
  std::optional<EditData> edit;
  int frame_number = 0;
  double transport_seconds = 0.0;  // opening, verifying and reading the transport (its share of the load)
  double time = 0.0;  // frame_number / fps, seconds
  std::string scene_path, gather_path, transport_path, edit_path;
  // hex64 of each file's content (Container::content_hash for the containers); edit_hash empty without an edit.
  std::string scene_hash, gather_hash, transport_hash, edit_hash;
  // The opened gather set and transport, kept so edits named later are checked against them without re-reading.
  std::optional<Container> gather_file, transport_file;
};

// Opens every container first (magic, version, kind: a wrong kind is reported before any
// cross-check), then loads the scene and checks that the gather set was made from this
// scene, the transport from this gather set (and scene) and holds every row, and the edit
// (if `edit_path` is not empty; .edit or .cedit) for this transport, gather set and view
// set, and that gather set and transport were made with `light_units`. Every mismatch is an
// InputError naming the file and the fact. With TransportRead::ViewsOnly the transport's rows
// are not read (nor checked against the gather set beyond its hash) and no edit may be named.
//
// `frame` is the frame to read the shot at (scene time frame / fps: lights, and interp-keys'
// time weights); kTransportFrame is the transport's own. Another frame is allowed when its
// state key (frame_state_key: camera and geometry at that frame) equals the one the
// transport records, i.e. the transport is that frame's too (Makefile.shots shares one
// transport among such frames); otherwise, or when the transport records no key, InputError.
inline constexpr int kTransportFrame = -1;
ShotInputs load_shot_inputs(const std::string& scene_path, const std::string& gather_path,
                            const std::string& transport_path, LightUnits light_units,
                            const std::string& edit_path = "", TransportRead read = TransportRead::Everything,
                            int frame = kTransportFrame);

// An edit file (.edit or .cedit) checked against the loaded shot as load_shot_inputs checks it: made for this
// transport, gather set, scene and view set. InputError naming the file and the fact.
struct ShotEdit {
  EditData data;
  std::string hash;  // hex64 of the file's content hash
};
ShotEdit load_shot_edit(const ShotInputs& in, const std::string& edit_path);

}  // namespace icheat
