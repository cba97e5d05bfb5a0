// interp-keys' core (DESIGN §4, "Keyframes"): the edits of keyframes reprojected onto an
// in-between frame's view samples and interpolated in time. Each frame view sample is located
// in each key by surface location (the key's view samples re-evaluated on the frame from their
// parametric location: the same object, compatible normals, inverse-distance weights), and the
// keys' D, O Haar rows and view vectors are summed with spatial × temporal weights. The sum is
// linear, so it runs on the Haar coefficients; each row is then culled again to K.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "edit/edit_file.h"
#include "sampling/gather.h"
#include "sampling/view_samples.h"
#include "scene/scene.h"

namespace icheat {

enum class KeyInterpolation { Linear, Smooth };

// The weight of each key (index into `key_frames`, ascending and distinct) at `frame`. Linear:
// the two bracketing keys; smooth: uniform Catmull-Rom over the four keys around the bracket
// (the first and last key repeated at the ends). Outside the keys' range the nearest key alone
// (clamped). At a key's own frame that key alone, weight exactly 1.
std::vector<std::pair<std::size_t, double>> key_weights(const std::vector<int>& key_frames, int frame,
                                                        KeyInterpolation interp);

struct InterpKey {
  const EditData* edit = nullptr;  // a cedit carrying its view samples
  int frame = 0;
  std::string path;                // for messages
};

struct InterpKeysOptions {
  KeyInterpolation interp = KeyInterpolation::Linear;
  std::size_t keep = 100;  // coefficients per D and O row after interpolation; 0 = every nonzero
  bool half_storage = true;
};

// A frame view sample counts as found in a key when a compatible key sample lies within this
// many of the key's sample spacings (its distance to its nearest same-object neighbour).
inline constexpr float kCounterpartSpacings = 2.0f;

// `frame` is the scene at the frame's time, `gather` evaluated on it, `views` the frame's view
// samples (the transport's), `frame_number` its frame. Keys in any order, frames distinct.
// `report` receives rows, coefficients, the re-cull's errors and the disocclusion counts.
EditData interpolate_keys(const SceneFrame& frame, const GatherSet& gather, const ViewSet& views, int frame_number,
                          const std::vector<InterpKey>& keys, const InterpKeysOptions& options, nlohmann::json& report);

}  // namespace icheat
