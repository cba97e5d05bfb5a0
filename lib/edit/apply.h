// apply-edit's core: an edit specification applied to a keyframe's transport, giving the
// raw (sample-domain) edit D = S − 1, O per pair and the vectors (DESIGN §4, paper §5.2).
#pragma once

#include <nlohmann/json.hpp>
#include <vector>

#include "edit/derive.h"
#include "edit/edit_file.h"
#include "edit/spec.h"
#include "io/float_image.h"
#include "sampling/gather.h"
#include "sampling/view_samples.h"
#include "scene/scene.h"

namespace icheat {

struct ApplyInputs {
  const SceneAsset& asset;
  const SceneFrame& frame;
  const Camera& camera;
  const GatherSet& gather;
  const ViewSet& views;        // surfaces restored
  std::vector<glm::vec3> b;    // B(g_j) unedited; a lighting-dependent edit sees it through the earlier gather vectors
  std::string spec_path;
  ImageReader read_image;      // painted masks (image/image_compare.h read_image)
};

// Per-edit and total figures, including the change no per-channel transport can express
// (a black source channel): left undone and reported, never NaN, Inf or dropped silently.
struct ApplyReport {
  nlohmann::json edits = nlohmann::json::array();
  std::uint64_t edited_pairs = 0;
  std::uint64_t unrepresentable_pairs = 0;
  double unrepresentable_light = 0.0;  // Σ over pairs and channels of |wanted − achieved| transported light
  double requested_light = 0.0;        // Σ |wanted − original| over edited pairs and channels
  std::vector<std::uint32_t> worst_pixels;  // pixels with the most unrepresentable light, worst first
  std::uint64_t constant_rows = 0;     // rows folded into view scales s^v (eq. 5)
  std::uint64_t constant_columns = 0;  // columns folded into gather scales s^g (eq. 5)
  nlohmann::json to_json() const;
};

EditData apply_edit_spec(const EditSpec& spec, const ApplyInputs& inputs, ApplyReport& report);

// The sample-domain formula of DESIGN §4 for one view sample: s^v∘Σ_j (T + D∘T + O)∘B' + o^v,
// B' = s^g∘B + o^g, given its dense transport row (tests and references).
glm::dvec3 edited_indirect_reference(const EditData& edit, std::size_t view_index, const std::vector<glm::dvec3>& row,
                                     const std::vector<glm::vec3>& b);

}  // namespace icheat
