// The relighting engine (Hašan et al. 2006) with iCheat edits in the wavelet domain, DESIGN §4:
// B'_ind(v_i) = s^v_i ∘ (T_i + E_i)·W(s^g∘B + o^g) + o^v_i.
#pragma once

#include <cstdint>
#include <glm/glm.hpp>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "edit/edit_file.h"
#include "relight/edit_update.h"
#include "relight/gather_transfer.h"
#include "relight/products.h"
#include "sampling/gather.h"
#include "sampling/view_samples.h"
#include "scene/scene.h"
#include "shading/lighting.h"
#include "transport/transport.h"

namespace icheat {

struct RelightOptions {
  // Gather-to-gather bounces on top of T's one: B_{k+1} = B_d + F·B_k, k < bounces. kConverged iterates until a
  // bounce changes B by under kBounceTolerance of it (render-final's unlimited path length: the default).
  int bounces = kConverged;
  int gather_samples = 16;        // shadow rays to area lights per gather sample for B(g)
  int view_samples = 16;          // shadow rays to area lights per view sample for the direct layer
  std::size_t edit_keep = kEditKeepInputs;  // coefficients per E row (0 = every nonzero; default: T's + O's)
  std::size_t bounce_keep = 256;  // coefficients per F row (0 = every nonzero)
  // F read from this file when it was made for bounce_cache_key, else computed and written there (empty: computed
  // in memory every run); relight/gather_transfer.h's read_gather_transfer_file.
  std::string bounce_cache;
  nlohmann::json bounce_cache_key;
  bool compact = false;           // products over CompactRows (half the bytes; M ≤ 65536) instead of float rows
  std::uint64_t seed = 1;
};

struct RelightTimings {
  double direct = 0.0;        // direct light at view samples
  double gather = 0.0;        // B_d(g): direct light at gather samples
  double bounces = 0.0;       // the F iterations
  double transform = 0.0;     // W(B), W(B')
  double product = 0.0;       // T·W(B) (and T·W(B') when gather vectors change B)
  double edit_product = 0.0;  // E·W(B'), view vectors
  double total() const { return direct + gather + bounces + transform + product + edit_product; }
};

// Per view sample (in the view set's order). `indirect` is the unedited T·W(B); `edited_indirect` the edited
// B'_ind; with no edit they are equal.
struct RelightImage {
  std::vector<glm::vec3> emitted, direct, indirect, edited_indirect;
  std::vector<glm::vec3> gather_radiance;  // B(g) after the bounces, before the gather vectors
  int bounces = 0;                         // gather-to-gather bounces run (with kConverged: until converged)
  RelightTimings timings;
  std::uint64_t coefficients_read = 0;     // T, E and F coefficients the products read
  double coefficient_bytes = 16.0;         // bytes each T coefficient takes (packed: 2 + 2·rank on average; compact 8)
  double product_seconds() const { return timings.product + timings.edit_product + timings.bounces; }
  double bytes_read() const { return double(coefficients_read) * coefficient_bytes; }
};

// An edit made ready for a Relighter: its matrix update (and the update's compact rows), computed once. Relighters
// over the same rows and options can share it; it keeps a reference to the EditData, which must outlive it.
struct PreparedEdit {
  const EditData* edit = nullptr;
  std::optional<EditUpdate> update;     // empty when the edit has only vectors
  std::optional<CompactRows> compact;   // the update's rows as the products stream them (options.compact)
  double seconds = 0.0;                 // wall time of the whole preparation: the update and its compact rows
};

class Relighter {
 public:
  // `frame` is at the transport's time with any light overrides applied; `gather` evaluated at that frame; `views`
  // restored (restore_view_surfaces); `rows` all rows of the view set; `edit` may be null. The edit's matrix update
  // and, with bounces, F are computed here, once. With `packed` (the same rows as the file packs them) the product
  // streams those, and `rows` may hold only their offsets and errors (TransportRead::Packed): the matrix update
  // decodes the edited rows alone. The references must outlive the Relighter.
  Relighter(SceneFrame& frame, const GatherSet& gather, const ViewSet& views, const TransportRows& rows,
            const EditData* edit, const RelightOptions& options, const PackedRows* packed = nullptr);

  // Everything under the frame's current lights. The emissive surfaces' direct light is traced by the first call
  // only (light overrides change punctual lights alone); later calls trace the punctual lights' shadow rays.
  RelightImage relight();

  // For sweeps: caches the direct light of every light but `light` (and of the emitters), so relight_swept()
  // recomputes only frame.lights[light]'s contribution (shadow rays at view and gather samples) and the products.
  void hold_all_lights_but(std::size_t light);
  RelightImage relight_swept();

  // The edit the next relight() applies: one made by prepare_edit for these rows and options, or null for none.
  // Switching edits costs nothing beyond the first preparation of each.
  std::shared_ptr<const PreparedEdit> prepare_edit(const EditData* edit) const;
  void use_edit(std::shared_ptr<const PreparedEdit> edit);

  const EditUpdate* edit_update() const { return edit_ && edit_->update ? &*edit_->update : nullptr; }
  // Wall time prepare_edit took for the edit in use (the update, its decoding of packed rows, its compact rows).
  double edit_prepare_seconds() const { return edit_ ? edit_->seconds : 0.0; }
  // The rows the products read when options.compact (T, then E and F when present); null otherwise.
  const CompactRows* compact_transport() const { return compact_t_ ? &*compact_t_ : nullptr; }
  const CompactRows* compact_edit() const { return edit_ && edit_->compact ? &*edit_->compact : nullptr; }
  const PackedRows* packed_transport() const { return packed_; }
  // Bytes per T coefficient the products stream: packed 2 + 2·rank (mean over the rows), 8 compact, 16 float.
  double coefficient_bytes() const;
  const TransportRows* gather_transfer() const { return bounces_ ? &bounces_->transfer() : nullptr; }
  double transfer_seconds() const { return bounces_ ? bounces_->seconds() : 0.0; }
  SceneFrame& frame() { return frame_; }

 private:
  struct Direct {
    std::vector<glm::vec3> view, gather;
  };
  // Direct light from `lights` (and the emitters if `emitters`) at view and gather samples. The emitters' part is
  // the same under any punctual lights, so it is traced once, on first use (emitter_direct), and added.
  Direct direct_from(const std::vector<PunctualLight>& lights, bool emitters, RelightTimings& timings);
  RelightImage shade(const Direct& direct, RelightTimings timings);
  // The emissive surfaces' direct light at view and gather samples (empty vectors where they add none), traced on
  // the first call (its time added to `timings`) and kept.
  const Direct& emitter_direct(RelightTimings& timings);
  // The direct light `options` asks for at every view sample.
  std::vector<glm::vec3> view_direct(const DirectOptions& options) const;

  SceneFrame& frame_;
  const GatherSet& gather_;
  const ViewSet& views_;
  const TransportRows& rows_;
  const PackedRows* packed_ = nullptr;
  std::shared_ptr<const PreparedEdit> edit_;
  RelightOptions options_;
  std::vector<ShadingPoint> points_;  // the view samples ready for shading, made once (textures looked up)
  std::vector<glm::vec3> emitted_;
  std::optional<GatherBounces> bounces_;
  std::optional<CompactRows> compact_t_;
  std::optional<std::size_t> swept_;
  Direct held_;
  std::optional<Direct> emitter_direct_;
};

// Mean over view samples of each layer (RGB average), for summaries and tests.
nlohmann::json relight_image_means(const RelightImage& image);

}  // namespace icheat
