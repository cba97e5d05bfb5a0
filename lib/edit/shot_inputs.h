// Loading the inputs of a keyframe consistently for apply-edit and relight: the scene,
// its gather set and a frame's transport, checked to belong together (DESIGN §6).
#pragma once

#include <memory>
#include <string>

#include "io/container.h"
#include "sampling/gather.h"
#include "scene/scene.h"
#include "transport/transport.h"

namespace icheat {

struct ShotInputs {
  SceneAsset asset;
  std::unique_ptr<SceneFrame> frame;
  GatherSet gather;
  TransportFile transport;  // view surfaces restored on `frame`
  Camera camera;
  std::string gather_hash, transport_hash;  // hex content hashes of the two files
};

// InputError naming the file when the gather set was made from another scene or the
// transport from another gather set.
ShotInputs load_shot_inputs(const std::string& scene, const std::string& gather, const std::string& transport);

}  // namespace icheat
