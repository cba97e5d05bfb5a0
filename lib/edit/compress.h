// compress-edits' core: a raw edit's D and O rows projected into the gather set's Haar
// basis and culled row by row (DESIGN §5); constant rows and columns become vectors.
#pragma once

#include <nlohmann/json.hpp>

#include "edit/edit_file.h"

namespace icheat {

struct EditCompressOptions {
  std::size_t keep = 100;   // coefficients per row (the paper's setting); 0 = all nonzero
  double max_error = -1.0;  // ≥ 0: as few as meet this relative L2 error per row instead
  bool half_storage = true; // kept values rounded to the cedit's half floats (8 bytes per coefficient, the
                            // rounding reported in the row error) or kept as float (16 bytes)
};

// `report` receives coefficient counts, sizes and per-row errors.
EditData compress_edit(const EditData& raw, const EditCompressOptions& options, nlohmann::json& report);

// The inverse for references and tests: a cedit's rows back in the sample domain (dense
// reconstruction, only entries whose magnitude exceeds 0 are kept).
EditData decompress_edit(const EditData& cedit);

}  // namespace icheat
