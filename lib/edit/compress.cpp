// Edit compression.
#include "edit/compress.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <span>
#include <stdexcept>

#include "core/error.h"
#include "core/parallel.h"
#include "wavelet/haar.h"

namespace icheat {
namespace {

// Row r of D or O culled straight from its entries: RowCompressor::compress_sparse takes the sparse or the dense
// transform by density, with the same result, and throws for indices that do not ascend strictly (read_edit_file
// and apply_edit_spec never make such rows).
void compress_row(RowCompressor& compressor, const SparseRgbRows& rows, std::size_t r, const CullOptions& cull,
                  CulledRow& out) {
  std::uint64_t a = rows.offset[r], b = rows.offset[r + 1];
  compressor.compress_sparse(std::span<const std::uint32_t>(rows.index.data() + a, b - a),
                             std::span<const float>(rows.value.data() + 3 * a, 3 * (b - a)), cull, out);
}

bool all_zero(const SparseRgbRows& rows, std::size_t r) {
  for (std::uint64_t k = 3 * rows.offset[r]; k < 3 * rows.offset[r + 1]; ++k)
    if (rows.value[k] != 0.0f) return false;
  return true;
}

}  // namespace

EditData compress_edit(const EditData& raw, const EditCompressOptions& options, nlohmann::json& report) {
  if (raw.wavelet) throw std::logic_error("compress_edit takes a sample-domain edit");
  auto start = std::chrono::steady_clock::now();
  if (raw.pixels.size() != raw.rows.size()) throw std::logic_error("compress_edit: every edited row needs its pixel");
  std::size_t m = raw.gather_count, n = raw.view_count;
  EditData out;
  out.wavelet = true;
  out.half_storage = options.half_storage;
  out.view_count = n;
  out.gather_count = m;
  out.haar_size = haar_size(m);
  out.width = raw.width;
  out.height = raw.height;
  out.header = raw.header;
  out.views = raw.views;
  out.view_scale = raw.view_scale;
  out.view_offset = raw.view_offset;
  out.gather_scale = raw.gather_scale;
  out.gather_offset = raw.gather_offset;
  // Constant rows (eq. 5): D the same for every gather sample and O = 0 is a view scale.
  std::vector<bool> folded(raw.rows.size(), false);
  std::size_t constant_rows = 0;
  for (std::size_t r = 0; r < raw.rows.size(); ++r) {
    std::uint64_t a = raw.d.offset[r], b = raw.d.offset[r + 1];
    if (b - a != m || !all_zero(raw.o, r)) continue;
    bool constant = true;
    for (std::uint64_t k = a + 1; k < b && constant; ++k)
      for (int c = 0; c < 3; ++c) constant = constant && raw.d.value[3 * k + std::size_t(c)] == raw.d.value[3 * a + std::size_t(c)];
    if (!constant) continue;
    if (out.view_scale.empty()) {
      out.view_scale.assign(n, glm::vec3(1.0f));
      out.view_offset.assign(n, glm::vec3(0.0f));
    }
    glm::vec3 d(raw.d.value[3 * a], raw.d.value[3 * a + 1], raw.d.value[3 * a + 2]);
    out.view_scale[raw.rows[r]] *= 1.0f + d;  // s^v ∘ Σ (1+d) T B' = (s^v (1+d)) ∘ Σ T B'
    folded[r] = true;
    ++constant_rows;
  }
  std::vector<std::size_t> kept_rows;
  for (std::size_t r = 0; r < raw.rows.size(); ++r)
    if (!folded[r]) kept_rows.push_back(r);
  std::vector<CulledRow> d_rows(kept_rows.size()), o_rows(kept_rows.size());
  CullOptions cull;
  cull.keep = options.keep;
  cull.max_error = options.max_error;
  // One compressor per thread, not per chunk: its buffers are several M-sized vectors.
  PerThread<RowCompressor> compressors([m] { return RowCompressor(m, 3); });
  parallel_chunks(kept_rows.size(), 8, [&](std::size_t r0, std::size_t r1) {
    RowCompressor& compressor = compressors.local();
    for (std::size_t k = r0; k < r1; ++k) {
      compress_row(compressor, raw.d, kept_rows[k], cull, d_rows[k]);
      compress_row(compressor, raw.o, kept_rows[k], cull, o_rows[k]);
    }
  });
  double max_err = 0, sum_err = 0;
  std::size_t err_count = 0;
  for (std::size_t k = 0; k < kept_rows.size(); ++k) {
    out.rows.push_back(raw.rows[kept_rows[k]]);
    out.pixels.push_back(raw.pixels[kept_rows[k]]);
    for (auto* pair : {&d_rows[k], &o_rows[k]}) {
      // The file's half-float storage adds its rounding (orthogonal to the dropped coefficients) to the row error.
      std::array<double, 3> rounding{};
      if (options.half_storage) rounding = round_row_to_storage(pair->value);
      glm::vec3 e;
      for (int c = 0; c < 3; ++c) {
        double energy = pair->total_energy[c], stored = pair->stored_error[c];
        e[c] = float(energy > 0 ? std::sqrt(stored * stored + rounding[c] / energy) : stored);
      }
      (pair == &d_rows[k] ? out.d : out.o).append_row(pair->index, pair->value, e);
      for (int c = 0; c < 3; ++c) {
        if (pair->total_energy[c] <= 0) continue;
        max_err = std::max(max_err, double(e[c]));
        sum_err += e[c];
        ++err_count;
      }
    }
  }
  std::size_t raw_entries = raw.d.index.size(), coefficients = out.d.index.size() + out.o.index.size();
  report = {{"rows", out.rows.size()},
            {"constant_rows_as_view_vectors", constant_rows},
            {"coefficients", coefficients},
            {"coefficients_per_row", out.rows.empty() ? 0.0 : double(coefficients) / double(2 * out.rows.size())},
            {"raw_entries", raw_entries},
            // Index and RGB floats of every D and O entry: the raw edit's rows (O rows are stored only when nonzero).
            {"raw_bytes", (raw.d.index.size() + raw.o.index.size()) * (4 + 12)},
            {"storage", options.half_storage ? "half" : "float"},
            // The coefficients as stored before the file's zstd layer (file_bytes, from compress-edits, is the file).
            {"coefficient_bytes", coefficients * (options.half_storage ? (out.haar_size <= kCeditShortIndexLimit ? 2 : 4) + 6 : 16)},
            {"max_row_error", max_err},
            {"seconds", std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()},
            {"mean_row_error", err_count ? sum_err / double(err_count) : 0.0}};
  return out;
}

EditData decompress_edit(const EditData& c) {
  EditData out = c;
  out.wavelet = false;
  out.d = SparseRgbRows{};
  out.o = SparseRgbRows{};
  std::size_t m = c.gather_count;
  std::vector<double> back(m);
  for (std::size_t r = 0; r < c.rows.size(); ++r) {
    std::vector<std::uint32_t> index(m);
    for (std::size_t j = 0; j < m; ++j) index[j] = std::uint32_t(j);
    for (int which = 0; which < 2; ++which) {
      const SparseRgbRows& rows = which == 0 ? c.d : c.o;
      CulledRow row;
      row.index.assign(rows.index.begin() + std::ptrdiff_t(rows.offset[r]), rows.index.begin() + std::ptrdiff_t(rows.offset[r + 1]));
      row.value.assign(rows.value.begin() + std::ptrdiff_t(3 * rows.offset[r]), rows.value.begin() + std::ptrdiff_t(3 * rows.offset[r + 1]));
      std::vector<float> rgb(3 * m);
      for (int ch = 0; ch < 3; ++ch) {
        reconstruct(row, 3, ch, m, back);
        for (std::size_t j = 0; j < m; ++j) rgb[3 * j + std::size_t(ch)] = float(back[j]);
      }
      (which == 0 ? out.d : out.o).append_row(index, rgb);
    }
  }
  return out;
}

}  // namespace icheat
