// Skipping rows the image does not need (DESIGN §3, "Skipped rows"): neighbouring view samples on one surface have
// nearly the same transport row, so rows are computed on a coarse lattice of pixels first and a sample in between
// takes the linear interpolation (in Haar coefficients) of its lattice neighbours' rows where the neighbours lie on
// its surface and their rows agree within the error budget; every other row is computed, with visibility decided per
// far gather cluster where a few probe rays agree (transport/cluster_visibility.h).
#pragma once

#include <cstdint>
#include <optional>

#include "transport/cluster_visibility.h"
#include "transport/transport.h"

namespace icheat {

// A row's origin, stored per row in the transport's `row_source` section.
enum class RowSource : std::uint8_t { kComputed = 0, kInterpolated = 1 };

struct SkipOptions {
  // The relative error budget: a row is interpolated only where its neighbours' coarse Haar coefficients differ from
  // their mean by at most this share of the mean's norm, in every channel. 0 computes every row (compute_transport).
  double error = 0.0;
  // The coarse lattice is every 2^levels-th pixel in x and y; the levels between are filled from the level above.
  int levels = 2;
  // Neighbours are compatible when they lie on the same glTF node, their normals (turned to the eye) are within
  // acos(normal_cos) of the sample's, and each lies within plane_slope·distance of the sample's tangent plane (a
  // depth step between two parallel surfaces of one object fails this).
  double normal_cos = 0.9;
  double plane_slope = 0.1;
  // The agreement is judged on the Haar coefficients below this index: the scaling coefficient and the levels of
  // clusters of at least M/coarse gather samples, which carry what a smooth light vector sees. Finer coefficients
  // differ between neighbours wherever a gather sample is near (the 1/r² peak moves with the receiver) without
  // moving the relit image; judged on 256 instead, room 320x240 interpolated about half as many rows.
  std::size_t coarse = 16;
  // Cluster visibility for the rows that are computed (transport/cluster_visibility.h): a cluster is far when its
  // radius is at most cluster_ratio × error × its distance (0.3 at the default budget); 0 traces every pair.
  // Clusters of fewer than cluster_min_samples are traced per sample. The README gives the measurements behind
  // these values.
  double cluster_ratio = 3.0;
  int cluster_probes = 4;
  std::size_t cluster_min_samples = 32;
};

// The default budget of precompute-transport --skip-error (README gives what it measured).
inline constexpr double kDefaultSkipError = 0.1;

struct SkipStats {
  std::uint64_t computed = 0;            // rows traced, lattice and fallback, including neighbours a shard needs
  std::uint64_t interpolated = 0;        // rows of the output taken from neighbours
  std::uint64_t refused_geometry = 0;    // candidates whose neighbours are missing or on another surface
  std::uint64_t refused_agreement = 0;   // candidates whose neighbours' rows disagree beyond the budget
  ClusterCounts clusters;                // cluster visibility of the computed rows of the output
};

// Rows [row_begin, row_end) as compute_transport computes them, with rows skipped as above; rows.row_source says
// which. The result depends only on the inputs and options, not on the thread count or on the shard: a shard computes
// the lattice neighbours it needs outside its range as well. With options.error = 0 it is compute_transport.
TransportRows compute_transport_skipping(const SceneFrame& frame, const ViewSet& views, const GatherSet& gather,
                                         const TransportOptions& options, const SkipOptions& skip, SkipStats& stats);

// The same rows, packed (transport/packed_rows.h) when `pack` is given and M fits 16-bit indices: `packed` holds the
// bytes pack_rows gives for the rows above, and `rows` everything but the coefficients (row_offset, row_error,
// row_energy, row_source and stats; index and value empty), as read_transport_file's TransportRead::Packed leaves
// them. Skipped rows are packed straight from their culled rows, in parallel, each freed once packed: they are
// never assembled as float rows. Otherwise `rows` holds the float rows and `packed` is empty.
struct SkippedTransport {
  TransportRows rows;
  std::optional<PackedRows> packed;
};
SkippedTransport compute_transport_skipping(const SceneFrame& frame, const ViewSet& views, const GatherSet& gather,
                                            const TransportOptions& options, const SkipOptions& skip, SkipStats& stats,
                                            const std::optional<PackOptions>& pack);

}  // namespace icheat
