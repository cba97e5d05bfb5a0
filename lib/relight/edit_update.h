// The paper's matrix update E = D∘T + O, formed once per loaded edit.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "edit/edit_file.h"
#include "transport/transport.h"

namespace icheat {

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

}  // namespace icheat
