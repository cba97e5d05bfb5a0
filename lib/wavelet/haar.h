// Orthonormal 1D Haar basis over the gather column index, and per-row culling of transport / edit rows (DESIGN §5).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace icheat {

// Gather samples are numbered in the leaf order of a balanced binary cluster tree, so a 1D Haar transform over the
// column index is the tree's Haar basis. A row of m samples is padded with zero columns to M = haar_size(m).
//
// Coefficient layout for M = 2^L ("heap" order):
//   [0]          the scaling coefficient, sum(v) / sqrt(M);
//   [k], k >= 1  the detail at level l = floor(log2 k), covering the columns [j·w, (j + 1)·w) with j = k − 2^l and
//                w = M / 2^l: (sum of the left half − sum of the right half) / sqrt(w).
// Index 1 is the top-level detail, 2..3 the next level, ..., M/2..M−1 the finest pairs.

// The smallest power of two >= m (1 for m = 0).
std::size_t haar_size(std::size_t m);

// In place; v.size() must be a power of two and scratch.size() >= v.size(). The overloads without scratch use a
// thread-local buffer (allocated once per thread and size).
void haar_forward(std::span<double> v, std::span<double> scratch);
void haar_inverse(std::span<double> v, std::span<double> scratch);
void haar_forward(std::span<double> v);
void haar_inverse(std::span<double> v);

// Out of place: the m = samples.size() samples padded with zeros into coefficients.size() == haar_size(m)
// coefficients, and back: the first samples.size() <= coefficients.size() values of the inverse. scratch.size() >=
// coefficients.size(); no buffer may overlap another.
void haar_forward_padded(std::span<const double> samples, std::span<double> coefficients, std::span<double> scratch);
void haar_inverse_truncated(std::span<const double> coefficients, std::span<double> samples, std::span<double> scratch);

// A row of C channels culled to one shared set of Haar coefficients.
struct CulledRow {
  std::vector<std::uint32_t> index;  // ascending coefficient indices
  std::vector<float> value;          // index.size() * channels, interleaved: value[i * channels + c]
  // Per channel, in double. relative_error = sqrt(dropped) / sqrt(total), 0 when total is 0. The dropped energy is
  // total − kept where that is far above its rounding (> 1e-6·total), else (and always in max-error mode) summed
  // over the dropped coefficients themselves, so a lossless row reports exactly 0. By Parseval relative_error is the
  // relative L2 error of the row rebuilt from the kept coefficients in double, over all M padded columns; over the m
  // real columns (all a zero-padded light vector sees) the error is at most that. stored_error adds the rounding of
  // the kept values to float: the same error for reconstruct() on this row.
  std::array<double, 3> total_energy{}, kept_energy{}, relative_error{}, stored_error{};
};

// Both give the same result. kStreaming selects as the transform runs, reading back only the blocks of coefficients
// that can beat the current K-th best (candidates buffered, cut back with nth_element); kNthElement runs std::nth_element over all coefficients afterwards,
// the measured baseline (DESIGN §9).
enum class CullMethod { kStreaming, kNthElement };

struct CullOptions {
  // The `keep` coefficients of largest combined energy sum_c coef_c², ties to the lower index; 0 keeps every nonzero
  // coefficient.
  std::size_t keep = 100;
  // >= 0: instead of `keep`, as few coefficients as give relative_error <= max_error in every channel (channels with
  // total 0 satisfy it trivially). Exactly the smallest set for one channel; for several, the shortest prefix in
  // order of sum_c coef_c² / total_c, then pruned so that no single coefficient can be dropped (the exact minimum is
  // a covering problem). Ties go to the lower index.
  double max_error = -1;
  CullMethod method = CullMethod::kStreaming;  // for `keep` only
};

// Which transform compress_sparse() runs. The result is the same either way; kAuto picks by density and run length
// (see RowCompressor::kSparseCrossover), the others are for tests and benchmarks.
enum class SparsePath { kAuto, kSparse, kDense };

// Transforms and culls rows of m samples per channel. Reusable, one per thread: it owns every buffer, so compress()
// does not allocate once its buffers and `out` have grown to their working sizes.
class RowCompressor {
 public:
  RowCompressor(std::size_t m, int channels);  // channels in 1..3

  // rows[c] points at m doubles (sample domain, not padded). Zero coefficients are never kept. Throws RuntimeError
  // for a row whose energy is not finite (NaN / Inf values, or magnitudes beyond ~1e150 whose squares overflow).
  void compress(const double* const* rows, const CullOptions& options, CulledRow& out);

  // The same row given by its nonzero entries: samples index[i] (strictly ascending, < m) with the channels() values
  // value[i * channels() + c], every other sample 0. Gives exactly what compress() gives on the row densified (in
  // double): the same kept indices, bit-identical values (signs of zeros included) and bit-identical energies and
  // errors. Tile by tile (2048 columns) as compress() works: a tile with many entries goes through the dense tile
  // transform itself; one with few through a sparse transform that does the dense one's operations on the same
  // pairs (an absent sample is the dense transform's +0) and adds the energies to the dense transform's sums in
  // their order; tiles without entries cost nothing. So a row costs about O(nnz · levels) for scattered entries and
  // O(nnz + runs · levels) for runs of contiguous ones, instead of O(M); entries whose values are all +0 count as
  // absent. Throws RuntimeError for bad indices or value counts, and as compress() does for non-finite energy.
  void compress_sparse(std::span<const std::uint32_t> index, std::span<const float> value, const CullOptions& options,
                       CulledRow& out, SparsePath path = SparsePath::kAuto);

  // kAuto takes the sparse path below this fraction nnz / M of entries, or when the entries' runs of contiguous
  // columns are kSparseMinRun long on average; else the dense one (densify, compress()). The crossover is where
  // scattered entries stop gaining from the sparse path (`wavelet_bench --sparse` measures it; figures in the README).
  static constexpr double kSparseCrossover = 0.3;
  static constexpr std::size_t kSparseMinRun = 16;
  // Within the sparse path, a tile goes through the dense tile transform when the sparse one's estimated work,
  // sum over its nonzero entries of 1 + bit_width(gap to the previous one − 1), is at least this fraction of its
  // columns (the speed is flat between 0.15 and 0.6 on runs, scattered entries and real edits).
  static constexpr double kDenseTileFraction = 0.25;

  std::size_t samples() const { return m_; }
  std::size_t padded_size() const { return size_; }
  int channels() const { return channels_; }

 private:
  struct Entry {
    double key;
    std::uint32_t index;
  };
  double* coefficients(int c) { return coefficients_.data() + static_cast<std::size_t>(c) * size_; }
  // The coefficients the selection reads, all at coefficients(c)[k]. Dense: every k < M. Sparse (compress_sparse):
  // the n that transform_sparse wrote (coefficients_ holds stale values elsewhere), as segments, and one by one in
  // ascending order in support_ once build_support() has run.
  struct View {
    std::size_t n;
    bool sparse;
  };
  // Coefficients k in [begin, end) (range: a dense tile's level), or k = sparse_index_[begin, end) (a sparse tile's
  // level, or a level over the tile averages), ascending within; bucket = bit_width(k) for all of them, so
  // segments ordered by bucket, stably, are in ascending index.
  struct Segment {
    std::uint32_t bucket;
    bool range;
    std::size_t begin, end;
  };
  std::uint32_t column(std::size_t p) const { return view_.sparse ? support_[p] : static_cast<std::uint32_t>(p); }
  void build_support();
  template <int C>
  std::array<double, 3> transform(const double* const* rows, std::size_t stream_keep);
  template <int C>
  std::array<double, 3> transform_sparse(const std::uint32_t* index, const float* value, std::size_t nnz);
  void select_and_emit(const CullOptions& options, bool streamed, const std::array<double, 3>& total, CulledRow& out);
  template <int C>
  void select_top_sparse(std::size_t keep);
  template <int C>
  void offer(std::size_t k, std::size_t keep, Entry& bar);
  Entry cut_offers(std::size_t keep);
  void select_all_nonzero();
  void select_top_nth_element(std::size_t keep);
  std::array<double, 3> weights(const std::array<double, 3>& total) const;
  template <int C>
  std::array<double, 3> select_max_error(double max_error, const std::array<double, 3>& total);
  void prune(double max_error, const std::array<double, 3>& total, std::array<double, 3>& dropped);
  void sort_kept();
  void emit(const std::array<double, 3>& total, const std::array<double, 3>* dropped, CulledRow& out);

  std::size_t m_, size_;
  int channels_;
  std::vector<double> coefficients_;     // channels × size_
  std::vector<double> scratch_;          // transform levels and tile averages
  std::vector<double> block_max_;        // the largest energy of each block of 16 coefficients
  std::vector<std::uint8_t> kept_mask_;  // all 0 between uses
  double kth_energy_fraction_ = 0.0;     // half the last streamed row's K-th energy / its total: a starting bar
  std::vector<std::uint32_t> kept_;
  std::vector<Entry> entries_;          // top-K candidates; nth_element's entries; prune candidates
  std::vector<double> cut_keys_;        // cut_offers' copy of the candidates' keys
  std::vector<Entry> candidates_;       // max-error mode: 2M entries (candidates, partition space), on first use
  std::vector<std::uint32_t> removed_;  // max-error mode: pruned indices
  View view_{};
  // Sparse path: one sparse tile's nodes of the current level (analysed in place); the tile averages; the indices
  // of the coefficients sparse tiles and the levels over the tile averages wrote; the support in ascending order;
  // the first entry of each run of contiguous entries, then nnz (compress_sparse's index pass); segments as made
  // and ordered; a dense tile's samples (C × tile floats, all 0 between uses); dense_rows_ (C × m) for kDense, on
  // first use.
  std::vector<std::uint32_t> node_pos_, tile_pos_, sparse_index_, support_, run_start_;
  std::vector<double> node_value_, tile_value_, dense_rows_;
  std::vector<float> tile_samples_;
  std::vector<Segment> segments_, ordered_;
  std::vector<std::size_t> bucket_start_;
  bool support_built_ = false;
};

// The dot product of channel c of a culled row with a dense vector of M = haar_size(m) wavelet coefficients (by
// Parseval, the row times the sample-domain vector).
double sparse_dot(const CulledRow& row, int channels, int c, std::span<const double> dense_coefficients);

// Channel c of a culled row rebuilt into the first m sample-domain values of out (out.size() >= m).
void reconstruct(const CulledRow& row, int channels, int c, std::size_t m, std::span<double> out);

}  // namespace icheat
