// Transport rows in their packed encoding (DESIGN §6, container 1.3), as the transport file stores them and
// relight's product streams them straight from the file's mapping.
//
// A row's kept Haar coefficients t_k (RGB) are factored over the row's own channel basis: t_k ≈ Σ_q s_qk · u_q,
// q < rank, where u_q are the leading eigenvectors of the row's 3×3 channel Gram matrix Σ_k t_k t_kᵀ. A Lambertian
// receiver's row is one colour (its albedo) times a scalar row, and a dielectric's adds a colourless specular lobe,
// so rank 1 or 2 reproduces most rows to the rounding. Each row takes the smallest rank whose error in every
// channel is within the tolerance. Per coefficient the encoding holds a 16-bit Haar index (M ≤ 65536) and `rank`
// IEEE half values s_qk / scale_q; the row's basis holds u_q · scale_q, scale_q = max_k |s_qk|. Bytes per
// coefficient: 2 + 2·rank (4 for a rank-1 row against 16 for float RGB with a 32-bit index).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "core/shared_array.h"

namespace icheat {

inline constexpr std::size_t kPackedMaxHaarSize = 65536;

struct TransportRows;

struct PackedRows {
  std::size_t gather_count = 0;  // m
  std::size_t haar_size = 0;     // M ≤ kPackedMaxHaarSize
  std::size_t row_begin = 0;
  SharedArray<std::uint64_t> row_offset = {0};  // coefficients of row r: [row_offset[r], row_offset[r+1])
  SharedArray<std::uint16_t> words;             // per coefficient: its index, then `rank` half values
  SharedArray<std::uint8_t> rank;               // per row, 1..3
  SharedArray<float> basis;                     // 9 per row: basis[9r + 3q + c], component q's channel c
  // Per row and channel: relative L2 error of the encoding against the float row it was made from, ‖t̂_c − t_c‖ /
  // ‖t_c‖ over the kept coefficients (factoring and rounding; Parseval: also in the sample domain), so
  // |Δ(row·B)_c| ≤ encode_error_c·‖t_c‖·‖W(B)_c‖.
  SharedArray<float> encode_error;
  SharedArray<float> row_error;   // as TransportRows: culling's relative L2 error, 3 per row
  SharedArray<float> row_energy;  // as TransportRows: Σ T² per channel, 3 per row
  SharedArray<std::uint8_t> row_source;
  // Derived on load (not stored): the first word of each row, rows() + 1 entries.
  std::vector<std::uint64_t> word_offset = {0};
  std::size_t rows() const { return row_offset.size() - 1; }
  std::uint64_t coefficients() const { return row_offset.back(); }
  // Fills word_offset from row_offset and rank; false when the words do not add up to `words`' size.
  bool derive_word_offsets();
};

struct PackOptions {
  // The largest relative L2 error per channel a row's factoring may add; a row that needs more takes a higher rank.
  double tolerance = 1e-3;
};

// std::invalid_argument when haar_size exceeds kPackedMaxHaarSize. The same bytes for any thread count.
PackedRows pack_rows(const TransportRows& rows, const PackOptions& options = {});

// One row's kept coefficients: `count` ascending indices and their interleaved RGB values.
struct RowCoefficients {
  const std::uint32_t* index = nullptr;
  const float* value = nullptr;
  std::size_t count = 0;
};
// Rows 0..rows as row(r) gives them, packed as pack_rows packs the same rows (the same bytes, for any thread count),
// in parallel from the first row to the stored words: row(r) is called once per row, from any thread and in any
// order, and release(r) (when given) right after row r is packed, so a caller holding its rows in separate blocks
// can free each as it goes. Fills haar_size, row_offset, words, rank, basis and encode_error; gather_count,
// row_begin, row_error, row_energy and row_source are the caller's. std::invalid_argument as pack_rows.
PackedRows pack_rows(std::size_t haar_size, std::size_t rows, const std::function<RowCoefficients(std::size_t)>& row,
                     const std::function<void(std::size_t)>& release = {}, const PackOptions& options = {});
// Float rows back from the packed ones (every row; or, with `only`, just those rows, the others left empty);
// std::out_of_range when a decoded row has an index past the basis.
TransportRows unpack_rows(const PackedRows& rows);
TransportRows unpack_rows(const PackedRows& rows, std::span<const std::uint32_t> only);
// Row r (0-based within `rows`) decoded into index[0 .. count) and value[0 .. 3·count), count its coefficients:
// the values unpack_rows gives it. std::out_of_range when an index is past the basis.
void decode_packed_row(const PackedRows& rows, std::size_t r, std::uint32_t* index, float* value);
// The same decoding by Imath's table, whatever the processor has (decode_packed_row converts halves in hardware
// where it can): for tests that the two give the same floats.
void decode_packed_row_portable(const PackedRows& rows, std::size_t r, std::uint32_t* index, float* value);

}  // namespace icheat
