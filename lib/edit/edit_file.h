// Edit files (DESIGN §4, §6): an edit stored as the change from identity, D = S − 1 and
// O, per channel, for the edited view-sample rows only, plus the gather and view vectors.
// kind "edit": rows in the sample domain (index = gather sample j), exact, from apply-edit.
// kind "cedit": rows in the gather set's Haar basis (index = coefficient k), culled, from
// compress-edits or interp-keys. Both share this one structure and codec.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <glm/glm.hpp>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/shared_array.h"

namespace icheat {

class Container;

// Sparse rows with RGB values: row r has entries [offset[r], offset[r+1]). Read from a file, the
// u32 / f32 sections are borrowed from its mapping (a raw edit is gigabytes), not copied.
struct SparseRgbRows {
  SharedArray<std::uint64_t> offset = {0};
  SharedArray<std::uint32_t> index;
  SharedArray<float> value;  // 3 per entry
  SharedArray<float> error;  // per row and channel: relative L2 error dropped and rounded (cedit), 0 for edit
  std::size_t rows() const { return offset.size() - 1; }
  void append_row(const std::vector<std::uint32_t>& idx, const std::vector<float>& rgb, glm::vec3 row_error = {});
};

// The keyframe's view samples (DESIGN §2: edit files are self-contained), all n of them: a
// final renderer interpolates an edit between the samples nearest a surface point, and an
// unedited neighbour (D = O = 0) must count as such. Empty in files made before container 1.2.
struct EditViewSamples {
  std::vector<std::uint32_t> pixel, triangle;
  std::vector<std::int32_t> node;       // object (glTF node) id, -1 for none
  std::vector<glm::vec2> bary;          // (b1, b2) on `triangle`
  std::vector<glm::vec3> position, normal;  // at the keyframe; normal = shading normal
  std::size_t size() const { return pixel.size(); }
  bool empty() const { return pixel.empty(); }
};

struct EditData {
  bool wavelet = false;          // false: kind "edit" (sample domain); true: "cedit"
  bool half_storage = false;     // cedit rows rounded by round_row_to_storage and stored so (else float)
  std::size_t view_count = 0;    // n of the transport the edit was made for
  std::size_t gather_count = 0;  // m
  std::size_t haar_size = 0;     // M
  std::vector<std::uint32_t> rows;  // edited view-sample indices, ascending
  std::vector<std::uint32_t> pixels;  // the pixel (y·width + x) of each edited row, for images
  int width = 0, height = 0;          // the shot's image
  SparseRgbRows d, o;               // D = S − 1 and O for each edited row (edit: an O row is empty when all its
                                    // offsets are 0, else on D's entries; cedit: each culled on its own)
  // Vectors (eq. 5); empty when no edit touches them. Size n (view) or m (gather).
  std::vector<glm::vec3> view_scale, view_offset, gather_scale, gather_offset;
  EditViewSamples views;  // view sample i of the transport the edit was made for, i < view_count
  // interp-keys only (empty otherwise): per view sample, how many of the keys it interpolates
  // had no counterpart for it (disocclusion); kNoKey where none had, so it is unedited.
  std::vector<std::uint8_t> disocclusion;
  static constexpr std::uint8_t kNoKey = 255;
  nlohmann::json header;  // provenance, parameters, report

  bool identity() const {
    return rows.empty() && view_scale.empty() && view_offset.empty() && gather_scale.empty() && gather_offset.empty();
  }
};

// cedit storage (DESIGN §5): each row's values as IEEE half floats times a per-row
// power-of-two scale (the smallest ≥ its largest |value|, so value/scale is exact and in
// [−1, 1]), and 16-bit indices when M ≤ 65536: 8 bytes per coefficient instead of 16.
// Rounds one row's RGB values (3 per entry) to what a cedit stores and returns per channel
// the squared L2 norm of the change; compress-edits reports it in the row error. Rounding
// twice changes nothing, so a rounded row is written and read back bit for bit.
std::array<double, 3> round_row_to_storage(std::span<float> rgb);
inline constexpr std::size_t kCeditShortIndexLimit = 65536;  // M up to which cedit indices take 16 bits

struct ViewSet;
// What an edit file keeps of the view samples (positions and normals as the frame gives them).
EditViewSamples edit_view_samples(const ViewSet& views);

void write_edit_file(const std::string& path, const EditData& edit);
// Reads and checks an "edit" or "cedit" file (expected_kind names which; empty = either).
EditData read_edit_file(const Container& file, const std::string& expected_kind = "");

}  // namespace icheat
