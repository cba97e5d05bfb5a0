// Views of shot files for `inspect`: per-pixel images of per-row quantities (--image)
// and rows decoded back to gather-sample values (--decode-row), for transport, edit and
// cedit files.
#pragma once

#include <cstdint>
#include <string>

namespace icheat {

class Container;

// Quantities: transport: row_error, row_energy, coefficients; edit/cedit: d_magnitude,
// o_magnitude, coefficients, and (cedit) row_error. Writes a float EXR of the shot's size.
void write_quantity_image(const Container& file, const std::string& quantity, const std::string& exr_path);
// CSV "j,r,g,b" (transport) or "j,d_r,d_g,d_b,o_r,o_g,o_b" (edit, cedit) of one row in the
// sample domain; `row` is the view-sample index (transport) or the edited-row index.
void write_decoded_row(const Container& file, std::uint64_t row, const std::string& csv_path);

}  // namespace icheat
