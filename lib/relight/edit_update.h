// The paper's matrix update E = D∘T + O, formed once per loaded edit.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "edit/edit_file.h"
#include "transport/packed_rows.h"
#include "transport/transport.h"

namespace icheat {

// The paper's matrix update: E_i = D_i∘T_i + O_i for every edited row, in the gather set's Haar basis over the m
// real columns (the padding is zero), culled to `keep` coefficients (0 = every nonzero). Done once per loaded edit;
// only the products are repeated when lighting changes.
struct EditUpdate {
  std::vector<std::uint32_t> view_rows;  // the view sample of each E row (the edit's rows, ascending)
  TransportRows e;                       // E in the gather set's Haar basis; row_error = the cull's relative error
  double seconds = 0.0;                  // wall time
  double rows_per_second() const { return seconds > 0 ? double(view_rows.size()) / seconds : 0.0; }
};

// Never densifies (DESIGN §4): D and O are piecewise constant with breakpoints only where their coefficients'
// supports begin, split or end. A T coefficient over which D is constant becomes D's value times it, at its own
// index; the few that straddle a breakpoint of D are multiplied with D piece by piece and the product's jumps
// transformed exactly (a unit step at p has Haar coefficients only on the log M supports around p). O is added in
// its own coefficients. Cost per row O(K_T + K_D + (K_D + S) log M + M/64), S the straddling coefficients, instead
// of O(m): no sort (sums are marked in a bitmap and read back in index order) and no allocation per row. Culling
// keeps the `keep` coefficients of largest combined RGB energy, ties to the lower index (DESIGN §5). Rows run in
// parallel in fixed chunks, so E is the same for any thread count.
EditUpdate compute_edit_update(const TransportRows& t, const EditData& edit, std::size_t keep);
// The same over packed rows, each edited row decoded (as unpack_rows decodes it) straight into the thread's scratch:
// the same E as over the decoded rows, and `seconds` counts the decoding.
EditUpdate compute_edit_update(const PackedRows& t, const EditData& edit, std::size_t keep);

// `keep` for an E row as many coefficients as the row's T and O hold together (relight's default). Where D is
// constant over the row (a scale), E = D·T + O then loses nothing T and O hold; where D varies, E is culled to the
// budget of the rows it was formed from, never coarser than the transport it edits.
inline constexpr std::size_t kEditKeepInputs = std::numeric_limits<std::size_t>::max();
// The coefficients one E row is culled to (0 = every nonzero): `keep`, or t_count + o_count for kEditKeepInputs.
std::size_t edit_row_keep(std::size_t keep, std::size_t t_count, std::size_t o_count);

// The same update formed in the sample domain: T, D and O rebuilt to m values per channel, combined and
// transformed again. The reference the sparse one is tested and benchmarked against; equal to it up to double
// rounding before the cull.
EditUpdate compute_edit_update_dense(const TransportRows& t, const EditData& edit, std::size_t keep);

}  // namespace icheat
