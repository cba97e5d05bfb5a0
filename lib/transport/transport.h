// Transport rows (DESIGN §3): T_c(i,j) = f_r,c(x_i; ω_ij, ω_o)·cosθ_i·cosθ_j·V(i,j)·ΔA_j /
// max(r², r_min²), one row per view sample, projected into the gather set's Haar basis
// and culled as soon as it is computed (the dense matrix is never held).
#pragma once

#include <cstdint>
#include <glm/glm.hpp>
#include <limits>
#include <optional>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <vector>

#include "sampling/gather.h"
#include "transport/packed_rows.h"
#include "sampling/view_samples.h"
#include "scene/scene.h"

namespace icheat {

class Container;

// The near field (DESIGN §3), off by default: with radius r > 0, the surfaces closer to a receiver than
// r_c = r·r_min are integrated by `rays` rays sampled from the receiver's BRDF instead of by the gather samples there
// (whose pairs then do not contribute). A ray whose first hit y lies within r_c adds f_r·cosθ_i/(pdf·N) to
// T(v, g(y)), g(y) the gather column (GatherColumns, the mapping an edited final render uses), unless g(y)'s
// reflecting side faces away from the receiver. The rays' random numbers are keyed by the view sample's pixel, so a
// row does not depend on the rows computed beside it. Off, pairs closer than r_min are bounded at r_min.
struct NearField {
  double radius = 0.0;  // r_c in units of r_min; 0 = off
  int rays = 64;
};
struct TransportOptions {
  // 1024 of 16384: at 256 the relit one-bounce image mean drops 3% (cornell) to 12% (room)
  // against keeping all (bench/transport.sh); 1024 keeps it within 0.6% on cornell.
  std::size_t keep = 1024;  // coefficients kept per row; 0 = every nonzero coefficient
  double max_error = -1.0;  // ≥ 0: keep as few as meet this relative L2 error per row instead
  std::size_t row_begin = 0, row_end = std::numeric_limits<std::size_t>::max();  // a shard of rows
  NearField near_field;
};

struct TransportStats {
  std::uint64_t pairs = 0;         // n·m of the computed rows
  std::uint64_t rays = 0;          // visibility rays traced after skipping
  std::uint64_t visible = 0;       // of those, unoccluded
  double seconds_rows = 0.0;       // tracing + BRDF evaluation (thread-seconds)
  double seconds_compress = 0.0;   // transform + culling (thread-seconds)
};

// Compressed rows: row r's coefficients are index[row_offset[r] .. row_offset[r+1]),
// with RGB values value[3·k .. 3·k+3).
struct TransportRows {
  std::size_t gather_count = 0;  // m
  std::size_t haar_size = 0;     // M (m padded to a power of two)
  std::size_t row_begin = 0;     // index of the first row in the full view set
  std::vector<std::uint64_t> row_offset = {0};
  std::vector<std::uint32_t> index;
  std::vector<float> value;
  std::vector<float> row_error;   // relative L2 error dropped, 3 per row
  std::vector<float> row_energy;  // Σ T² per channel, 3 per row (sample domain)
  // Per row, how it was made (transport/skip.h's RowSource); empty when every row was computed (no section is written).
  std::vector<std::uint8_t> row_source;
  TransportStats stats;
  std::size_t rows() const { return row_offset.size() - 1; }
  std::uint64_t coefficients() const { return row_offset.back(); }
};

// The unoccluded transport of one pair (receiver p, gather sample j) — the single
// definition of T (DESIGN §3) that every tool evaluates. Returns false when the pair
// cannot contribute (either end faces away, zero BRDF, coincident points); otherwise
// sets t (RGB), the distance r and the unit direction wi from receiver to source.
struct ShadingPoint;
bool unoccluded_pair_transport(const ShadingPoint& p, const GatherSet& g, std::size_t j, glm::dvec3& t, float& r,
                               glm::vec3& wi);

inline constexpr std::uint64_t kNearFieldSeed = 0x6e6561726669656cull;
double near_field_radius(const GatherSet& g, const NearField& near);  // r_c in scene units, 0 when off
class GatherColumns;
// Adds receiver p's near field to its dense row (channel c at row[c·m + j]).
void add_near_field(const SceneFrame& frame, const ShadingPoint& p, std::uint32_t pixel, const GatherSet& g,
                    const NearField& near, const GatherColumns& columns, double* row);

// Appends a culled row to `rows` and releases it (rows may be gigabytes: none is held twice).
struct CulledRow;
void append_culled_row(TransportRows& rows, CulledRow& row);
// Culled rows, in row order, as one TransportRows of rows 0..culled.size(), each released as it joins.
TransportRows assemble_culled_rows(std::vector<CulledRow>& culled, std::size_t gather_count, std::size_t haar_size);

// The gather-to-gather transfer F for multiple bounces: T with gather sample j as the receiver, on its reflecting
// side, f_r·cosθ_j taken as the energy-equivalent diffuse lobe a_j(cosθ_j)/π·cosθ_j of GatherSet::reflectance (the
// lobe gather_direct_radiance uses, so F·B is what B(g) would be for light arriving from the other gather samples):
//   F_c(j,l) = a_j,c(cosθ_j)/π · cosθ_j · cosθ_l · V(j,l) · ΔA_l / max(r², r_min²)
// evaluated by T's own kernel (geometric term, facing rules, visibility). Dense rows of the receivers
// [first, first + count), count ≤ 16 (neighbours in the cluster order keep the 16 rays to one source coherent):
// receiver a's channel c at rows[(3a + c)·m + l]. Every entry is written.
void gather_transfer_rows(const SceneFrame& frame, const GatherSet& gather, std::size_t first, int count, double* rows);

// Computes rows [row_begin, row_end) of the view set (clamped to its size).
TransportRows compute_transport(const SceneFrame& frame, const ViewSet& views, const GatherSet& gather,
                                const TransportOptions& options);

// The culled rows of the view samples `samples` (any subset, any order): out[k] is sample samples[k]'s row, exactly
// the row compute_transport gives it (a row does not depend on the samples traced beside it). Adds to `stats`.
// With `clusters`, visibility is decided per gather cluster where it can be (transport/cluster_visibility.h), and
// counts[k] receives what was decided for sample samples[k]'s row (still independent of the samples beside it).
struct CullOptions;
struct ClusterVisibility;
struct ClusterCounts;
void compute_culled_rows(const SceneFrame& frame, const ViewSet& views, const GatherSet& gather,
                         std::span<const std::size_t> samples, const CullOptions& cull, std::span<CulledRow> out,
                         TransportStats& stats, const ClusterVisibility* clusters = nullptr,
                         std::span<ClusterCounts> counts = {}, const NearField& near = {});

// One dense, uncompressed row in the sample domain (tests and references).
std::vector<glm::dvec3> transport_row_dense(const SceneFrame& frame, const ViewSample& view, const GatherSet& gather,
                                            const NearField& near = {});

// Haar coefficients of a gather vector (per channel, padded to M), for products with rows.
std::vector<glm::dvec3> gather_vector_coefficients(std::span<const glm::vec3> values, std::size_t haar_size);
// Σ_j T(i,j)∘B(g_j) for every row, from the compressed rows and B's coefficients.
std::vector<glm::vec3> multiply_rows(const TransportRows& rows, std::span<const glm::dvec3> coefficients);

// Container I/O, kind "transport": the view samples of the rows and the rows, in one of two encodings (DESIGN §6):
// packed (transport/packed_rows.h; container 1.3, header row_encoding "packed16", the default; M ≤ 65536) or float
// (coef_index u32 and coef_value f32 RGB, 16 bytes per coefficient, as container 1.2 wrote them; always for
// M > 65536).
enum class RowEncoding { Float, Packed };
inline constexpr const char* kPackedEncodingName = "packed16";
void write_transport_file(const std::string& path, const ViewSet& views, const TransportRows& rows,
                          nlohmann::json header, RowEncoding encoding = RowEncoding::Packed, const PackOptions& pack = {});
void write_transport_file(const std::string& path, const ViewSet& views, const PackedRows& rows,
                          nlohmann::json header);
struct TransportFile {
  ViewSet views;  // surface points are reconstructed only partially: see read_transport_file
  TransportRows rows;
  // A packed file's rows as stored (borrowed from the mapping, which they keep alive); empty for a float file.
  std::optional<PackedRows> packed;
  nlohmann::json header;
};
// ViewsOnly leaves `rows` empty: for a tool that needs the frame's view samples alone
// (interp-keys), not the hundreds of MB of rows. Packed decodes no rows: `packed` holds a packed file's rows and
// `rows` only their offsets, errors, energies and sources (a float file's rows are read as with Everything).
// Everything also decodes packed rows into `rows`. The file is verified whole either way.
enum class TransportRead { Everything, ViewsOnly, Packed };
TransportFile read_transport_file(const Container& file, TransportRead read = TransportRead::Everything);
// The row sections of a container of `rows` rows (row_offset, row_error, row_energy), checked against the count and
// for ascending offsets (InputError naming the file); views into the file.
struct RowSections {
  std::span<const std::uint64_t> offset;
  std::span<const float> error, energy;
};
RowSections read_row_sections(const Container& file, std::size_t rows);
// Float rows (coef_index, coef_value) over `sections`, checked against them and out.haar_size, copied into out with
// the sections (gather_count, haar_size and row_begin are the caller's).
void read_float_rows(const Container& file, const RowSections& sections, TransportRows& out);
// Concatenates shards (in row order) into the rows of a full run; InputError on gaps,
// overlaps or shards from different runs.
TransportFile merge_transport_shards(const std::vector<Container>& shards);

}  // namespace icheat
