// relight: the direct-to-indirect preview engine (Hašan et al. 2006) with iCheat edits applied in the wavelet domain,
// DESIGN §4 "Estimators that must agree": B'_ind(v_i) = s^v_i ∘ (T_i + E_i)·W(s^g∘B + o^g) + o^v_i.
#pragma once

#include <cstdint>
#include <functional>
#include <glm/glm.hpp>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "edit/edit_file.h"
#include "render/lighting.h"
#include "sampling/gather.h"
#include "sampling/view_samples.h"
#include "scene/scene.h"
#include "transport/transport.h"
#include "wavelet/haar.h"

namespace icheat {

// ------------------------------------------------------------------ inputs

// The files of one relight, read, verified and checked to belong together: the gather set was made from this scene,
// the transport from this gather set, the edit (if any) for this transport and gather set. Every mismatch is an
// InputError naming the file and the fact.
struct RelightInputs {
  SceneAsset asset;
  GatherSet gather;          // as stored (evaluate it at `time`)
  TransportFile transport;   // all rows of one frame (a shard is refused)
  std::optional<EditData> edit;
  double time = 0.0;         // the transport's frame / fps, seconds
  int frame = 0;
  std::string scene_path, gather_path, transport_path, edit_path;
  // hex64 of each file's content (Container::content_hash for the containers); edit_hash empty without an edit.
  std::string scene_hash, gather_hash, transport_hash, edit_hash;
};

// Opens every container first (magic, version, kind: a wrong kind is reported before any cross-check), then loads
// the scene and checks identities. `edit_path` may be empty.
RelightInputs load_relight_inputs(const std::string& scene_path, const std::string& gather_path,
                                  const std::string& transport_path, const std::string& edit_path);

// ------------------------------------------------------------------ light overrides

// --light NAME:intensity=X | NAME:color=R,G,B | NAME:position=X,Y,Z | NAME:direction=X,Y,Z
struct LightOverride {
  enum class Field { Intensity, Color, Position, Direction };
  std::string light;
  Field field = Field::Intensity;
  glm::vec3 value{0.0f};
  std::string text;  // as given, for messages
};

// UsageError (exit 2) for malformed syntax or values.
LightOverride parse_light_override(const std::string& text);
// The index of light `name` in `lights`; InputError naming `scene` and listing the known lights otherwise.
std::size_t find_light(const std::vector<PunctualLight>& lights, const std::string& name, const std::string& scene);
// Applies the overrides in order (a later one wins); unknown lights as find_light.
void apply_light_overrides(std::vector<PunctualLight>& lights, const std::vector<LightOverride>& overrides,
                           const std::string& scene);

// ------------------------------------------------------------------ precomputed operators

// Sparse RGB rows in the Haar basis of haar.h rebuilt into m sample-domain values per channel. Each coefficient is a
// step function on its support (+c/√w on the left half, −c/√w on the right), so a difference array and one prefix
// sum over m rebuild all three channels in one pass: O(K + m) per row instead of a level-by-level inverse per
// channel. Equal to reconstruct() up to double rounding. Reusable, one per thread; discard it after an exception.
class SparseHaarSynthesizer {
 public:
  explicit SparseHaarSynthesizer(std::size_t m);
  // A sparse row: `count` coefficients (any order) with RGB values value[3k..3k+3).
  struct Row {
    const std::uint32_t* index = nullptr;
    const float* value = nullptr;
    std::size_t count = 0;
  };
  // Channel c of the row goes to out[c·m .. c·m + m).
  void synthesize(const std::uint32_t* index, const float* value, std::size_t count, double* out);
  // The matrix update's row E = D∘T + O per channel, all three rows rebuilt in one pass (nine independent running
  // sums: the prefix sums are latency-bound one by one).
  void synthesize_update(Row t, Row d, Row o, double* out);

 private:
  // Adds row `r`'s steps into slots [slot, slot + 3) of a `stride`-wide interleaved difference array; returns the
  // scaling coefficient's constant per channel.
  void scatter(Row r, std::size_t stride, std::size_t slot, double* constant);

  std::size_t m_, size_;
  int levels_;
  std::vector<double> inv_sqrt_width_;  // 1/√(M / 2^l) per level l, and 1/√M for the scaling coefficient
  std::vector<double> diff_;            // up to 9 × m steps, interleaved; all zero between calls
};

// The paper's matrix update: E_i = D_i∘T_i + O_i for every edited row, formed in the sample domain (T_i, D_i, O_i
// rebuilt to m values per channel), then transformed and culled to `keep` coefficients (0 = every nonzero). Done
// once per loaded edit; only the products are repeated when lighting changes.
struct EditUpdate {
  std::vector<std::uint32_t> view_rows;  // the view sample of each E row (the edit's rows, ascending)
  TransportRows e;                       // E in the gather set's Haar basis; row_error = the cull's relative error
  double seconds = 0.0;                  // wall time
  double rows_per_second() const { return seconds > 0 ? double(view_rows.size()) / seconds : 0.0; }
};
EditUpdate compute_edit_update(const TransportRows& t, const EditData& edit, std::size_t keep);

// The gather-to-gather transfer F for multi-bounce (transport's gather_transfer_rows: T with gather sample j as the
// receiver, f_r cosθ_j taken as the diffuse lobe a_j(cosθ_j)/π·cosθ_j that gather_direct_radiance uses):
//   F_c(j,l) = a_j,c(cosθ_j)/π · cosθ_j · cosθ_l · V(j,l) · ΔA_l / max(r², r_min²)
// Rows in the Haar basis, culled to `keep` (0 = every nonzero).
TransportRows compute_gather_transfer(const SceneFrame& frame, const GatherSet& gather, std::size_t keep);

// ------------------------------------------------------------------ the sparse product

// W(B) laid out for the product: RGB and a zero pad per coefficient, one aligned 16-byte load each.
struct alignas(16) PackedCoefficient {
  float rgb[3];
  float pad;
};
std::vector<PackedCoefficient> pack_coefficients(std::span<const glm::dvec3> coefficients);

// Σ_k row_k ∘ w_k for every row: multiply_rows' product, streamed with SIMD loads and accumulated in float (the
// relight hot loop; multiply_rows accumulates in double and is the reference it is tested against). The same
// bytes for any thread count: each row is summed in one fixed order.
std::vector<glm::vec3> sparse_product(const TransportRows& rows, std::span<const PackedCoefficient> w);

// Rows in half the bytes for the product, which streams them from memory every frame (DESIGN §5: compact storage
// where its error is measured): per coefficient the RGB value divided by its row's largest |value| as IEEE half
// floats and a 16-bit Haar index (M ≤ 65536), 8 bytes instead of 16.
struct CompactCoefficient {
  std::uint16_t rgb[3];
  std::uint16_t index;
};
struct CompactRows {
  std::size_t haar_size = 0;
  std::vector<std::uint64_t> row_offset = {0};
  std::vector<CompactCoefficient> coefficients;
  std::vector<float> row_scale;  // the largest |value| of each row
  std::vector<float> row_error;  // per row and channel: relative L2 error of the rounding, measured (Parseval: also
                                 // in the sample domain), so |Δ(row·B)| ≤ row_error·||row||·||B||
  std::size_t rows() const { return row_offset.size() - 1; }
};
inline constexpr std::size_t kCompactMaxHaarSize = 65536;
// std::invalid_argument when haar_size exceeds kCompactMaxHaarSize.
CompactRows compact_rows(const TransportRows& rows);
// The product over compact rows (F16C conversion where the CPU has it, checked at run time).
std::vector<glm::vec3> sparse_product(const CompactRows& rows, std::span<const PackedCoefficient> w);

// ------------------------------------------------------------------ the engine

struct RelightOptions {
  int bounces = 0;                // gather-to-gather bounces on top of T's one: B_{k+1} = B_d + F·B_k, k < bounces
  int gather_samples = 16;        // shadow rays to area lights per gather sample for B(g)
  int view_samples = 16;          // shadow rays to area lights per view sample for the direct layer
  std::size_t edit_keep = 256;    // coefficients per E row (0 = every nonzero)
  std::size_t bounce_keep = 256;  // coefficients per F row (0 = every nonzero)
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
  RelightTimings timings;
  std::uint64_t coefficients_read = 0;     // T, E and F coefficients the products read
  double coefficient_bytes = 16.0;         // bytes each of them takes (8 with compact rows)
  double product_seconds() const { return timings.product + timings.edit_product + timings.bounces; }
  double bytes_read() const { return double(coefficients_read) * coefficient_bytes; }
};

// STREAM triad of the development machine (DESIGN §9), the ceiling the sparse product is compared against.
inline constexpr double kStreamBytesPerSecond = 40e9;

class Relighter {
 public:
  // `frame` is at the transport's time with any light overrides applied; `gather` evaluated at that frame; `views`
  // restored (restore_view_surfaces); `rows` all rows of the view set; `edit` may be null. The edit's matrix update
  // and, with bounces, F are computed here, once. The references must outlive the Relighter.
  Relighter(SceneFrame& frame, const GatherSet& gather, const ViewSet& views, const TransportRows& rows,
            const EditData* edit, const RelightOptions& options);

  // Everything under the frame's current lights.
  RelightImage relight();

  // For sweeps: caches the direct light of every light but `light` (and of the emitters), so relight_swept()
  // recomputes only frame.lights[light]'s contribution (shadow rays at view and gather samples) and the products.
  void hold_all_lights_but(std::size_t light);
  RelightImage relight_swept();

  const EditUpdate* edit_update() const { return edit_update_ ? &*edit_update_ : nullptr; }
  // The rows the products read when options.compact (T, then E and F when present); null otherwise.
  const CompactRows* compact_transport() const { return compact_t_ ? &*compact_t_ : nullptr; }
  const CompactRows* compact_edit() const { return compact_e_ ? &*compact_e_ : nullptr; }
  // Bytes per coefficient the products stream: 8 compact, 16 float.
  double coefficient_bytes() const { return compact_t_ ? 8.0 : 16.0; }
  const TransportRows* gather_transfer() const { return transfer_ ? &*transfer_ : nullptr; }
  double transfer_seconds() const { return transfer_seconds_; }
  SceneFrame& frame() { return frame_; }

 private:
  struct Direct {
    std::vector<glm::vec3> view, gather;
  };
  // Direct light from `lights` (and the emitters if `emitters`) at view and gather samples.
  Direct direct_from(const std::vector<PunctualLight>& lights, bool emitters, RelightTimings& timings);
  RelightImage shade(const Direct& direct, RelightTimings timings);

  SceneFrame& frame_;
  const GatherSet& gather_;
  const ViewSet& views_;
  const TransportRows& rows_;
  const EditData* edit_;
  RelightOptions options_;
  std::vector<ShadingPoint> points_;  // the view samples ready for shading, made once (textures looked up)
  std::vector<glm::vec3> emitted_;
  std::optional<EditUpdate> edit_update_;
  std::optional<TransportRows> transfer_;
  std::optional<CompactRows> compact_t_, compact_e_, compact_f_;
  double transfer_seconds_ = 0.0;
  std::optional<std::size_t> swept_;
  Direct held_;
};

// ------------------------------------------------------------------ sweeps

enum class SweepMode { Rotate, Scale };

// Light `base` at sweep frame f of `frames`: Rotate turns its position (and direction) about the vertical (+y) axis
// through `centre` by 2π·f/frames; Scale multiplies its intensity by 0.1 + 1.9·f/(frames − 1) (0.1× to 2×).
PunctualLight swept_light(const PunctualLight& base, glm::vec3 centre, SweepMode mode, int f, int frames);

struct SweepStats {
  int frames = 0;
  double seconds = 0.0;          // relight compute of all frames (the per-frame callback excluded)
  double product_seconds = 0.0;  // of which the sparse products
  std::uint64_t coefficients_read = 0;
  double bytes_read = 0.0;
  double frames_per_second() const { return seconds > 0 ? frames / seconds : 0.0; }
  double bandwidth() const { return product_seconds > 0 ? bytes_read / product_seconds : 0.0; }
};

// Animates frame.lights[light] over `frames` frames and calls on_frame(f, image) for each (which may write it).
SweepStats run_sweep(Relighter& relighter, std::size_t light, SweepMode mode, int frames,
                     const std::function<void(int, const RelightImage&)>& on_frame);

// ------------------------------------------------------------------ outputs

// Beauty (emitted + direct + edited indirect) as R,G,B, then direct.*, indirect.* (unedited), edited_indirect.*,
// as render-final lays out its layers; pixels that see nothing are 0. Atomic (write_exr).
void write_relight_exr(const std::string& path, const ViewSet& views, const RelightImage& image,
                       const nlohmann::json& metadata);
void write_relight_png(const std::string& path, const ViewSet& views, const RelightImage& image, float exposure_stops);

// Mean over view samples of each layer (RGB average), for summaries and tests.
nlohmann::json relight_image_means(const RelightImage& image);

}  // namespace icheat
