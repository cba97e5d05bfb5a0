// The matrix update: rows rebuilt, combined per channel, transformed and culled again.
#include "relight/edit_update.h"

#include <algorithm>
#include <stdexcept>

#include "core/parallel.h"
#include "core/progress.h"
#include "core/stopwatch.h"
#include "relight/haar_synthesis.h"
#include "wavelet/haar.h"

namespace icheat {
namespace {

// Row r of a sample-domain ("edit") D or O scattered into three channels of m values (channel c at dense + c·m).
void expand_sample_row(const SparseRgbRows& rows, std::size_t r, std::size_t m, double* dense) {
  std::fill(dense, dense + 3 * m, 0.0);
  for (std::uint64_t k = rows.offset[r]; k < rows.offset[r + 1]; ++k)
    for (int c = 0; c < 3; ++c) dense[std::size_t(c) * m + rows.index[k]] = rows.value[3 * k + std::size_t(c)];
}

}  // namespace

EditUpdate compute_edit_update(const TransportRows& t, const EditData& edit, std::size_t keep) {
  auto start = Clock::now();
  std::size_t m = t.gather_count, rows = edit.rows.size();
  if (edit.gather_count != m || edit.haar_size != t.haar_size || edit.d.rows() != rows || edit.o.rows() != rows)
    throw std::invalid_argument("compute_edit_update: the edit does not fit the transport rows");
  EditUpdate out;
  out.view_rows = edit.rows;
  std::vector<CulledRow> culled(rows);
  CullOptions cull;
  cull.keep = keep;
  Progress progress("edit matrix update", rows);
  struct Worker {  // per thread: M-sized buffers, reused by every chunk (each row overwrites what it reads)
    RowCompressor compressor;
    SparseHaarSynthesizer synthesizer;
    std::vector<double> tt, dd, oo;
  };
  PerThread<Worker> workers([&] {
    return Worker{RowCompressor(m, 3), SparseHaarSynthesizer(m), std::vector<double>(3 * m),
                  std::vector<double>(3 * m), std::vector<double>(3 * m)};
  });
  parallel_chunks(rows, 8, [&](std::size_t r0, std::size_t r1) {
    Worker& worker = workers.local();
    RowCompressor& compressor = worker.compressor;
    SparseHaarSynthesizer& synthesizer = worker.synthesizer;
    std::vector<double>&tt = worker.tt, &dd = worker.dd, &oo = worker.oo;
    for (std::size_t r = r0; r < r1; ++r) {
      std::size_t i = edit.rows[r];
      if (i < t.row_begin || i - t.row_begin >= t.rows())
        throw std::invalid_argument("compute_edit_update: edited row outside the transport rows");
      std::size_t row = i - t.row_begin;
      SparseHaarSynthesizer::Row t_row{t.index.data() + t.row_offset[row], t.value.data() + 3 * t.row_offset[row],
                                       t.row_offset[row + 1] - t.row_offset[row]};
      if (edit.wavelet) {
        auto sparse = [&](const SparseRgbRows& rows) {
          return SparseHaarSynthesizer::Row{rows.index.data() + rows.offset[r], rows.value.data() + 3 * rows.offset[r],
                                            rows.offset[r + 1] - rows.offset[r]};
        };
        synthesizer.synthesize_update(t_row, sparse(edit.d), sparse(edit.o), oo.data());
      } else {
        // Sample-domain rows: D and O scattered, T rebuilt only where the row has a scale part.
        expand_sample_row(edit.d, r, m, dd.data());
        expand_sample_row(edit.o, r, m, oo.data());
        if (edit.d.offset[r] != edit.d.offset[r + 1]) {
          synthesizer.synthesize(t_row.index, t_row.value, t_row.count, tt.data());
          for (std::size_t k = 0; k < 3 * m; ++k) oo[k] += dd[k] * tt[k];
        }
      }
      const double* channels[3] = {oo.data(), oo.data() + m, oo.data() + 2 * m};
      compressor.compress(channels, cull, culled[r]);
      progress.advance();
    }
  });
  progress.finish();
  out.e = assemble_culled_rows(culled, m, t.haar_size);
  out.seconds = seconds_since(start);
  return out;
}

}  // namespace icheat
