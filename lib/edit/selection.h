// Evaluation of 4D selections (DESIGN §4): smooth weights in [0,1] over view samples and
// over gather samples, from objects, materials, painted masks and regions.
#pragma once

#include <vector>

#include "edit/spec.h"
#include "io/float_image.h"
#include "sampling/gather.h"
#include "sampling/view_samples.h"
#include "scene/scene.h"

namespace icheat {

struct SelectionContext {
  const SceneAsset& asset;
  const SceneFrame& frame;
  const Camera& shot_camera;
  double time = 0.0;
  std::string spec_path;  // names the spec in errors
  ImageReader read_image;  // painted masks; a spec with a mask needs one
};

std::vector<float> view_weights(const Selection& s, const SelectionContext& context, const ViewSet& views);
std::vector<float> gather_weights(const Selection& s, const SelectionContext& context, const GatherSet& gather);
// Weight of scene nodes (used for occluder selections): index by node id.
std::vector<float> node_weights(const Selection& s, const SelectionContext& context);

}  // namespace icheat
