// The matrix update: the sparse product over D's breakpoints, and the dense reference (rows rebuilt, combined per
// channel, transformed and culled again).
#include "relight/edit_update.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <glm/glm.hpp>
#include <limits>
#include <stdexcept>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>
#include <utility>

#include "core/error.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "core/stopwatch.h"
#include "relight/haar_synthesis.h"
#include "transport/packed_rows.h"
#include "wavelet/haar.h"

namespace icheat {
namespace {

// Row r of a sample-domain ("edit") D or O scattered into three channels of m values (channel c at dense + c·m).
void expand_sample_row(const SparseRgbRows& rows, std::size_t r, std::size_t m, double* dense) {
  std::fill(dense, dense + 3 * m, 0.0);
  for (std::uint64_t k = rows.offset[r]; k < rows.offset[r + 1]; ++k)
    for (int c = 0; c < 3; ++c) dense[std::size_t(c) * m + rows.index[k]] = rows.value[3 * k + std::size_t(c)];
}

// Both updates' precondition: the edit's rows and columns are the transport's (TransportRows or PackedRows).
template <class Rows>
void check_edit_fits(const Rows& t, const EditData& edit) {
  std::size_t rows = edit.rows.size();
  if (edit.gather_count != t.gather_count || edit.haar_size != t.haar_size || edit.d.rows() != rows ||
      edit.o.rows() != rows)
    throw std::invalid_argument("compute_edit_update: the edit does not fit the transport rows");
}

}  // namespace

std::size_t edit_row_keep(std::size_t keep, std::size_t t_count, std::size_t o_count) {
  if (keep != kEditKeepInputs) return keep;
  return std::max<std::size_t>(1, t_count + o_count);
}

EditUpdate compute_edit_update_dense(const TransportRows& t, const EditData& edit, std::size_t keep) {
  auto start = Clock::now();
  std::size_t m = t.gather_count, rows = edit.rows.size();
  check_edit_fits(t, edit);
  EditUpdate out;
  out.view_rows = edit.rows;
  std::vector<CulledRow> culled(rows);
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
      CullOptions cull;
      cull.keep = edit_row_keep(keep, t_row.count, edit.o.offset[r + 1] - edit.o.offset[r]);
      compressor.compress(channels, cull, culled[r]);
      progress.advance();
    }
  });
  progress.finish();
  out.e = assemble_culled_rows(culled, m, t.haar_size);
  out.seconds = seconds_since(start);
  return out;
}

namespace {

// A piecewise-constant RGB function over the gather columns: value[q] on [at[q], at[q+1]), 0 before at[0]; the last
// value is 0 and holds from the last breakpoint on (which is ≤ m: nothing lives in the padding).
struct Steps {
  std::vector<std::uint32_t> at;
  std::vector<glm::dvec3> value;
};

// One sparse RGB row: `count` coefficients (Haar indices, or sample columns) with values value[3k .. 3k+3).
struct SparseRow {
  const std::uint32_t* index = nullptr;
  const float* value = nullptr;
  std::size_t count = 0;
  glm::dvec3 at(std::size_t e) const { return {value[3 * e], value[3 * e + 1], value[3 * e + 2]}; }
};

// RGB slots over [0, n), zero except where marked: sums land in place, and the marked slots are read back in
// ascending order (and cleared) by walking a bitmap over the words that were marked. No sort, and a row costs what
// it touches plus n/64 words at most, never O(n) values.
class MarkedSlots {
 public:
  // `track`: keep the range of marked words, so a read-back walks only those; without it every word is walked and
  // an add costs two comparisons less (for slots that are marked all over every time).
  MarkedSlots(std::size_t n, bool track) : value_(n, glm::dvec3(0.0)), bits_((n + 63) / 64, 0), track_(track) {
    if (!track_) lo_ = 0, hi_ = bits_.size();
  }
  void add(std::size_t k, const glm::dvec3& v) {
    value_[k] += v;
    std::size_t w = k >> 6;
    bits_[w] |= std::uint64_t(1) << (k & 63);
    if (track_) {
      lo_ = std::min(lo_, w);
      hi_ = std::max(hi_, w + 1);
    }
  }
  bool empty() const { return lo_ >= hi_; }  // (with track only)
  // add() without tracking, through pointers a hot loop keeps in registers (a store through the class's own members
  // could alias them, and the compiler would reload them after every add).
  struct Adder {
    glm::dvec3* value;
    std::uint64_t* bits;
    void add(std::size_t k, const glm::dvec3& v) const {
      value[k] += v;
      bits[k >> 6] |= std::uint64_t(1) << (k & 63);
    }
  };
  Adder adder() { return {value_.data(), bits_.data()}; }  // (without track only)
  // f(k, sum) for every marked slot in ascending k; all slots are zero and unmarked afterwards.
  template <class F>
  void drain(F&& f) {
    visit([&](std::uint32_t k, glm::dvec3& v) {
      f(k, v);
      v = glm::dvec3(0.0);
    });
  }
  // f(k, sum) for every marked slot in ascending k; unmarks them but leaves their sums for take().
  template <class F>
  void visit(F&& f) {
    for (std::size_t w = lo_; w < hi_; ++w) {
      std::uint64_t b = bits_[w];
      bits_[w] = 0;
      while (b) {
        std::size_t k = (w << 6) + std::size_t(__builtin_ctzll(b));
        b &= b - 1;
        f(std::uint32_t(k), value_[k]);
      }
    }
    if (track_) lo_ = SIZE_MAX, hi_ = 0;
  }
  // Slot k's sum, zeroed (after visit()).
  glm::dvec3 take(std::size_t k) {
    glm::dvec3 v = value_[k];
    value_[k] = glm::dvec3(0.0);
    return v;
  }

 private:
  std::vector<glm::dvec3> value_;
  std::vector<std::uint64_t> bits_;
  bool track_;
  std::size_t lo_ = SIZE_MAX, hi_ = 0;
};

// The last breakpoint at or before a column, for sorted breakpoints in [0, n]: a bitmap of them and, per 64-column
// word, the last one before it, made for the words they span (O(breakpoints + span/64)). A lookup is a clamp, two
// loads and a leading-zero count, with no branch. Positions are reported plus one, 0 for none.
class LastBreakpoint {
 public:
  explicit LastBreakpoint(std::size_t n) : bits_(n / 64 + 1, 0), before_(n / 64 + 1, 0) {}
  void set(const std::vector<std::uint32_t>& at) {
    for (std::uint32_t p : at) bits_[p >> 6] |= std::uint64_t(1) << (p & 63);
    low_ = at.front() >> 6;
    last_ = at.back();
    std::uint32_t previous = 0;
    for (std::size_t w = low_; w <= (last_ >> 6); ++w) {
      before_[w] = previous;
      if (bits_[w]) previous = std::uint32_t(w * 64 + 64 - std::size_t(__builtin_clzll(bits_[w])));
    }
  }
  // Back to no breakpoints (before_ is 0 outside the words set() spanned, as lookups left of them need).
  void clear(const std::vector<std::uint32_t>& at) {
    for (std::uint32_t p : at) bits_[p >> 6] = 0;
    std::fill(before_.begin() + std::ptrdiff_t(low_), before_.begin() + std::ptrdiff_t(last_ >> 6) + 1, 0u);
  }
  // The lookup, over pointers a hot loop keeps in registers.
  struct View {
    const std::uint64_t* bits;
    const std::uint32_t* before;
    std::size_t last;
    // 1 + the last breakpoint ≤ x, or 0 when there is none.
    std::uint32_t at_or_before(std::size_t x) const {
      std::size_t c = std::min(x, last), w = c >> 6;
      std::uint64_t masked = bits[w] & (~std::uint64_t(0) >> (63 - (c & 63)));
      std::uint32_t within = std::uint32_t(w * 64 + 64 - std::size_t(__builtin_clzll(masked | 1)));
      std::uint32_t use_within = 0u - std::uint32_t(masked != 0);  // a select, not a branch: masked is unpredictable
      return (within & use_within) | (before[w] & ~use_within);
    }
  };
  View view() const { return {bits_.data(), before_.data(), last_}; }

 private:
  std::vector<std::uint64_t> bits_;
  std::vector<std::uint32_t> before_;
  std::size_t low_ = 0, last_ = 0;
};

// The k-th largest of n positive finite values (1 ≤ k < n) and how many are strictly larger, given the least and
// the largest of them. A positive double's bits order as it does, so a histogram over their leading 13 bits
// (exponent and two mantissa bits) finds the bucket holding the k-th, and one nth_element over that bucket's few
// values finds it there.
class KthLargest {
 public:
  struct Result {
    double value;
    std::size_t above;
  };
  static std::uint32_t key(double v) {
    std::uint64_t b;
    std::memcpy(&b, &v, sizeof b);
    return std::uint32_t(b >> 50);
  }
  Result operator()(const double* v, std::size_t n, std::size_t k, double least, double largest) {
    std::uint32_t lo = key(least), hi = key(largest);
    // Two histograms, even and odd entries: a run of one bucket would chain every increment through memory.
    std::size_t range = hi - lo + 1;
    count_.assign(2 * range, 0);
    std::uint32_t* even = count_.data() - lo;
    std::uint32_t* odd = even + range;
    std::size_t i = 0;
    for (; i + 1 < n; i += 2) {
      ++even[key(v[i])];
      ++odd[key(v[i + 1])];
    }
    if (i < n) ++even[key(v[i])];
    // The bucket holding the k-th largest: above + held ≥ k > above, above counting the larger buckets. Found from
    // whichever end is nearer: from below it is the bucket where the count below it first exceeds n − k.
    std::size_t above = 0;
    std::uint32_t bucket = hi;
    if (n - k < k) {
      std::size_t below = 0;
      bucket = lo;
      while (below + even[bucket] + odd[bucket] <= n - k) {
        below += even[bucket] + odd[bucket];
        ++bucket;
      }
      above = n - below - (even[bucket] + odd[bucket]);
    } else {
      while (above + even[bucket] + odd[bucket] < k) {
        above += even[bucket] + odd[bucket];
        --bucket;
      }
    }
    std::size_t held = even[bucket] + odd[bucket], j = 0;
    candidates_.resize(held + 1);
    for (std::size_t e = 0; e < n; ++e) {
      candidates_[j] = v[e];
      j += key(v[e]) == bucket;
    }
    std::size_t rank = k - above;  // 1-based within the bucket
    auto begin = candidates_.begin(), end = begin + std::ptrdiff_t(held);
    std::nth_element(begin, begin + std::ptrdiff_t(rank - 1), end, std::greater<double>());
    double value = candidates_[rank - 1];
    for (auto it = begin; it != end; ++it) above += *it > value;
    return {value, above};
  }

 private:
  std::vector<std::uint32_t> count_;
  std::vector<double> candidates_;
};

// A culled row as cull() leaves it in the worker: count coefficients, and per channel the relative error of the cull
// and the row's energy (TransportRows' row_error and row_energy).
struct CulledCounts {
  std::size_t count = 0;
  std::array<float, 3> error{}, energy{};
};

// Per thread: the row's coefficients accumulate in M-sized slots of which only the marked ones are read and reset,
// so a row costs what it touches, never O(M).
class SparseUpdate {
 public:
  SparseUpdate(std::size_t m, std::size_t size)
      : m_(m),
        size_(size),
        acc_(size, false),
        steps_(size + 1, true),
        breakpoints_(size + 1),
        value_from_(size + 2, glm::dvec3(0.0)),
        index_(size),
        energy_(size),
        coef_(size) {
    while ((std::size_t(1) << levels_) < size_) ++levels_;
    inv_sqrt_width_.resize(std::size_t(levels_) + 1);
    for (int l = 0; l <= levels_; ++l) inv_sqrt_width_[std::size_t(l)] = 1.0 / std::sqrt(double(size_ >> l));
    ones_.at = {0, std::uint32_t(m)};
    ones_.value = {glm::dvec3(1.0), glm::dvec3(0.0)};
  }

  // E = D∘T + O for one row, culled, written where `place` says (see cull()).
  // `wavelet`: D and O are Haar rows; otherwise sample-domain rows.
  template <class Place>
  CulledCounts row(SparseRow t, SparseRow d, SparseRow o, bool wavelet, std::size_t keep, const Place& place) {
    if (wavelet) {
      steps_from_haar(d, d_steps_);
      add_product(d_steps_, t);
      add_product(ones_, o);  // O over the real columns only, as the sample domain has it
    } else {
      steps_from_samples(d, d_steps_);
      add_product(d_steps_, t);
      steps_from_samples(o, o_steps_);
      add_jumps(o_steps_);
    }
    return cull(keep, place);
  }

  // A packed row decoded into this thread's scratch (valid until the next call).
  SparseRow decode(const PackedRows& p, std::size_t r) {
    std::size_t count = p.row_offset[r + 1] - p.row_offset[r];
    if (t_index_.size() < count) {
      t_index_.resize(count);
      t_value_.resize(3 * count);
    }
    decode_packed_row(p, r, t_index_.data(), t_value_.data());
    return {t_index_.data(), t_value_.data(), count};
  }

 private:
  struct Support {
    std::size_t begin, middle, end;
    double height;  // 1/√w: the basis function is +height on [begin, middle), −height on [middle, end)
  };
  Support support(std::uint32_t k) const {
    if (k == 0) return {0, size_, size_, inv_sqrt_width_[0]};
    if (k >= size_) throw std::invalid_argument("compute_edit_update: coefficient index beyond haar_size(m)");
    int level = 31 - __builtin_clz(k);
    std::size_t w = size_ >> level, b = (std::size_t(k) - (std::size_t(1) << level)) * w;
    return {b, b + w / 2, b + w, inv_sqrt_width_[std::size_t(level)]};
  }

  // The steps of a Haar basis function, at its breakpoints below m, summed into steps_.
  void push_steps(std::uint32_t k, const glm::dvec3& v) {
    Support s = support(k);
    glm::dvec3 step = v * s.height;
    if (s.begin < m_) steps_.add(s.begin, step);
    if (s.middle < m_ && s.middle < s.end) steps_.add(s.middle, -2.0 * step);
    if (s.end < m_) steps_.add(s.end, step);
  }

  // steps_ read out into pieces over [0, m): a breakpoint only where the value changes, then 0 from m on.
  void steps_from_marked(Steps& out) {
    out.at.clear();
    out.value.clear();
    glm::dvec3 run(0.0), previous(0.0);
    steps_.drain([&](std::uint32_t p, const glm::dvec3& step) {
      run += step;
      if (run != previous) {
        out.at.push_back(p);
        out.value.push_back(run);
        previous = run;
      }
    });
    if (previous != glm::dvec3(0.0)) {
      out.at.push_back(std::uint32_t(m_));
      out.value.push_back(glm::dvec3(0.0));
    }
  }

  void steps_from_haar(SparseRow r, Steps& out) {
    for (std::size_t e = 0; e < r.count; ++e) push_steps(r.index[e], r.at(e));
    steps_from_marked(out);
  }

  void steps_from_samples(SparseRow r, Steps& out) {
    for (std::size_t e = 0; e < r.count; ++e) {
      if (r.index[e] >= m_) throw std::invalid_argument("compute_edit_update: sample column beyond the gather set");
      glm::dvec3 v = r.at(e);
      steps_.add(r.index[e], v);
      steps_.add(r.index[e] + 1, -v);
    }
    steps_from_marked(out);
  }

  // The Haar coefficients of J·H(x − p), H the unit step: the scaling function's J·(M − p)/√M and, on each support
  // [b, b + w) with p strictly inside, J·(b − p)/√w left of the middle and −J·(b + w − p)/√w from it on.
  void add_jump(std::size_t p, const glm::dvec3& jump) {
    const std::size_t size = size_;
    if (p >= size) return;
    const double* inv_sqrt_width = inv_sqrt_width_.data();
    MarkedSlots::Adder acc = acc_.adder();
    acc.add(0, jump * (double(std::int64_t(size - p)) * inv_sqrt_width[0]));
    if (p == 0) return;
    // The supports of width w = 2^shift > p's lowest set bit hold p strictly inside (p is a multiple of every finer
    // width). Widths are powers of two, so p / w is a shift; offsets are below 2^63, so they convert as signed.
    const int lowest = __builtin_ctzll(p);
    for (int l = 0, shift = levels_; shift > lowest; ++l, --shift) {
      // p's distance to the nearer end of its support [b, b + w), selected with a mask: which end is nearer is
      // unpredictable, and a branch on it is mispredicted every other time.
      std::int64_t w = std::int64_t(1) << shift, from_begin = std::int64_t(p) & (w - 1), from_end = w - from_begin;
      std::int64_t left = -std::int64_t(from_begin < from_end);
      double c = -double((from_begin & left) | (from_end & ~left));
      acc.add((std::size_t(1) << l) + (p >> shift), jump * (c * inv_sqrt_width[l]));
    }
  }

  // The coefficients of f itself, from its jumps.
  void add_jumps(const Steps& f) {
    glm::dvec3 previous(0.0);
    for (std::size_t q = 0; q < f.at.size(); ++q) {
      add_jump(f.at[q], f.value[q] - previous);
      previous = f.value[q];
    }
  }

  // The coefficients of d·x, x a Haar row. A coefficient of x whose support holds no breakpoint of d strictly inside
  // is d's value there times itself; the straddling ones are summed into a piecewise-constant function, multiplied
  // with d piece by piece and transformed from its jumps.
  void add_product(const Steps& d, SparseRow x) {
    if (d.at.empty()) return;
    std::uint32_t last = d.at.back();
    // A support [b, e) straddles a breakpoint of d when the last breakpoint ≤ e − 1 is past b; otherwise d's value on
    // it is the one that breakpoint starts (0 when there is none).
    breakpoints_.set(d.at);
    for (std::size_t q = 0; q < d.at.size(); ++q) value_from_[d.at[q] + 1] = d.value[q];
    const LastBreakpoint::View breakpoints = breakpoints_.view();
    const glm::dvec3* value_from = value_from_.data();
    MarkedSlots::Adder acc = acc_.adder();
    const std::size_t size = size_;
    for (std::size_t e = 0; e < x.count; ++e) {
      std::uint32_t k = x.index[e];
      if (k >= size) throw std::invalid_argument("compute_edit_update: coefficient index beyond haar_size(m)");
      // The support of k (the scaling function's is that of coefficient 1, the whole basis).
      std::uint32_t kk = std::max(k, 1u);
      int level = 31 - __builtin_clz(kk);
      std::size_t w = size >> level, begin = (std::size_t(kk) - (std::size_t(1) << level)) * w;
      std::uint32_t from = breakpoints.at_or_before(begin + w - 1);
      if (from > begin + 1)
        push_steps(k, x.at(e));
      else
        acc.add(k, value_from[from] * x.at(e));
    }
    breakpoints_.clear(d.at);
    if (steps_.empty()) return;
    x_at_.clear();
    x_step_.clear();
    steps_.drain([&](std::uint32_t p, const glm::dvec3& step) {
      x_at_.push_back(p);
      x_step_.push_back(step);
    });
    glm::dvec3 xs(0.0), dv(0.0), g_previous(0.0);
    std::size_t e = 0, q = 0;
    while (true) {
      std::uint32_t p = last;
      if (e < x_at_.size()) p = std::min(p, x_at_[e]);
      if (q < d.at.size()) p = std::min(p, d.at[q]);
      if (e < x_at_.size() && x_at_[e] == p) xs += x_step_[e++];
      for (; q < d.at.size() && d.at[q] == p; ++q) dv = d.value[q];
      glm::dvec3 g = dv * xs;
      if (g != g_previous) {
        add_jump(p, g - g_previous);
        g_previous = g;
      }
      if (p >= last) break;
    }
  }

  // The `keep` coefficients of largest combined energy, ties to the lower index, in ascending order (DESIGN §5),
  // written as floats where `place(count)` says (an index and an RGB value array of `count` entries, asked once the
  // count is known); every slot is reset. The coefficients arrive in index order, so the selection is a threshold
  // (the keep-th largest energy) and one pass in order that writes the kept ones straight to their place.
  template <class Place>
  CulledCounts cull(std::size_t keep, const Place& place) {
    std::size_t n = 0;
    bool finite = true;
    glm::dvec3* coef = coef_.data();
    double least = std::numeric_limits<double>::infinity(), largest = 0.0;  // of the positive energies
    acc_.drain([&](std::uint32_t k, const glm::dvec3& v) {
      double energy = v.x * v.x + v.y * v.y + v.z * v.z;
      finite &= energy <= std::numeric_limits<double>::max();  // false for inf and NaN
      index_[n] = k;
      energy_[n] = energy;
      coef[n] = v;
      least = std::min(least, energy > 0 ? energy : least);
      largest = std::max(largest, energy);
      n += energy > 0;  // (an underflowing energy leaves nothing behind either)
    });
    if (!finite) throw RuntimeError("matrix update", "an edited row's energy is not finite");
    std::size_t kept = n;
    // Kept: energy above the keep-th largest, and of those equal to it the lowest indices.
    double threshold = 0.0;
    std::size_t ties = n;
    if (keep > 0 && n > keep) {
      KthLargest::Result kth = kth_largest_(energy_.data(), n, keep, least, largest);
      threshold = kth.value;
      ties = keep - kth.above;
      kept = keep;
    }
    auto [out_index, out_value] = place(kept);
    // One pass in index order: the kept coefficients written, the dropped energy summed in two sums (even and odd
    // entries) so the additions do not wait on each other; the kept energy is summed in index order.
    glm::dvec3 dropped_sums[2] = {glm::dvec3(0.0), glm::dvec3(0.0)}, kept_energy(0.0);
    const double* energy = energy_.data();
    const std::uint32_t* index = index_.data();
    std::size_t j = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const glm::dvec3 v = coef[i];
      bool tie = energy[i] == threshold && ties > 0;
      ties -= tie;
      if (energy[i] > threshold || tie) {
        out_index[j] = index[i];
        for (int c = 0; c < 3; ++c) out_value[3 * j + std::size_t(c)] = float(v[c]);
        kept_energy += v * v;
        ++j;
      } else {
        dropped_sums[i & 1] += v * v;
      }
    }
    glm::dvec3 dropped = dropped_sums[0] + dropped_sums[1];
    CulledCounts out;
    out.count = kept;
    for (int c = 0; c < 3; ++c) {
      double total = kept_energy[c] + dropped[c];
      if (!std::isfinite(total)) throw RuntimeError("matrix update", "an edited row's energy is not finite");
      out.error[std::size_t(c)] = float(total > 0 ? std::sqrt(dropped[c] / total) : 0.0);
      out.energy[std::size_t(c)] = float(total);
    }
    return out;
  }

  std::size_t m_, size_;
  int levels_ = 0;
  std::vector<double> inv_sqrt_width_;
  MarkedSlots acc_;    // the row's Haar coefficients
  MarkedSlots steps_;  // steps of a piecewise-constant function at its breakpoints (0 .. m)
  LastBreakpoint breakpoints_;
  std::vector<glm::dvec3> value_from_;  // [1 + p]: d's value from its breakpoint p on; [0] stays 0
  std::vector<std::uint32_t> x_at_;
  std::vector<glm::dvec3> x_step_;
  std::vector<std::uint32_t> index_;  // the row's nonzero coefficients in ascending order, and their energies
  std::vector<double> energy_;
  std::vector<glm::dvec3> coef_;      // and their sums
  KthLargest kth_largest_;
  std::vector<std::uint32_t> t_index_;
  std::vector<float> t_value_;
  Steps d_steps_, o_steps_, ones_;
};

// The update over the rows of `t` (TransportRows or PackedRows) that `t_row(worker, row)` yields, row counted from
// t's first row.
template <class Rows, class RowOf>
EditUpdate sparse_update(const Rows& t, const EditData& edit, std::size_t keep, const RowOf& t_row) {
  auto start = Clock::now();
  std::size_t m = t.gather_count, rows = edit.rows.size();
  check_edit_fits(t, edit);
  EditUpdate out;
  out.view_rows = edit.rows;
  // Rows are formed in parallel, a chunk of rows at a time into a buffer of its own, and appended to E in row order
  // by one thread at a time while the others go on forming rows (a pipeline): no pass over E before or after. With a
  // keep > 0 (fixed, or T's + O's count per row) E's arrays are reserved for the most the rows can hold, so appending
  // never moves them and their memory is first touched as rows land.
  TransportRows& e = out.e;
  e.gather_count = m;
  e.haar_size = t.haar_size;
  e.row_offset.assign(rows + 1, 0);
  e.row_error.resize(3 * rows);
  e.row_energy.resize(3 * rows);
  auto sparse = [](const SparseRgbRows& s, std::size_t r) {
    return SparseRow{s.index.data() + s.offset[r], s.value.data() + 3 * s.offset[r], s.offset[r + 1] - s.offset[r]};
  };
  auto t_row_index = [&](std::size_t r) {
    std::size_t i = edit.rows[r];
    if (i < t.row_begin || i - t.row_begin >= t.rows())
      throw std::invalid_argument("compute_edit_update: edited row outside the transport rows");
    return i - t.row_begin;
  };
  if (keep > 0) {
    std::uint64_t most = 0;
    for (std::size_t r = 0; r < rows; ++r) {
      std::size_t row = t_row_index(r), t_count = t.row_offset[row + 1] - t.row_offset[row];
      most += std::min(edit_row_keep(keep, t_count, sparse(edit.o, r).count), t.haar_size);
    }
    e.index.reserve(most);
    e.value.reserve(3 * most);
  }
  constexpr std::size_t kGrain = 16;
  struct Chunk {
    std::size_t r0 = 0, r1 = 0;
    std::vector<std::uint32_t> index;  // the chunk's rows one after another (grown, never shrunk: reused)
    std::vector<float> value;
    std::uint64_t count = 0;           // coefficients held
  };
  // Chunks enter and leave the pipeline in order and at most `tokens` are in flight, so chunk c can use buffer
  // c mod tokens: the chunk that used it last has left.
  const std::size_t tokens = 2 * std::size_t(std::max(1, tbb::this_task_arena::max_concurrency()));
  std::vector<Chunk> buffers(tokens);
  std::size_t next = 0;
  PerThread<SparseUpdate> workers([&] { return SparseUpdate(m, t.haar_size); });
  tbb::parallel_pipeline(
      tokens,
      tbb::make_filter<void, Chunk*>(tbb::filter_mode::serial_in_order,
                                     [&](tbb::flow_control& flow) -> Chunk* {
                                       if (next >= rows) {
                                         flow.stop();
                                         return nullptr;
                                       }
                                       Chunk* c = &buffers[(next / kGrain) % tokens];
                                       c->r0 = next;
                                       c->r1 = next = std::min(rows, next + kGrain);
                                       c->count = 0;
                                       return c;
                                     }) &
          tbb::make_filter<Chunk*, Chunk*>(
              tbb::filter_mode::parallel,
              [&](Chunk* c) {
                SparseUpdate& worker = workers.local();
                for (std::size_t r = c->r0; r < c->r1; ++r) {
                  SparseRow o_row = sparse(edit.o, r), tr = t_row(worker, t_row_index(r));
                  auto place = [&](std::size_t count) -> std::pair<std::uint32_t*, float*> {
                    if (c->index.size() < c->count + count) {
                      c->index.resize(c->count + count);
                      c->value.resize(3 * (c->count + count));
                    }
                    return {c->index.data() + c->count, c->value.data() + 3 * c->count};
                  };
                  CulledCounts counts = worker.row(tr, sparse(edit.d, r), o_row, edit.wavelet,
                                                   edit_row_keep(keep, tr.count, o_row.count), place);
                  c->count += counts.count;
                  e.row_offset[r + 1] = counts.count;
                  std::copy(counts.error.begin(), counts.error.end(), e.row_error.begin() + std::ptrdiff_t(3 * r));
                  std::copy(counts.energy.begin(), counts.energy.end(), e.row_energy.begin() + std::ptrdiff_t(3 * r));
                }
                return c;
              }) &
          tbb::make_filter<Chunk*, void>(tbb::filter_mode::serial_in_order, [&](Chunk* c) {
            for (std::size_t r = c->r0; r < c->r1; ++r) e.row_offset[r + 1] += e.row_offset[r];
            e.index.insert(e.index.end(), c->index.begin(), c->index.begin() + std::ptrdiff_t(c->count));
            e.value.insert(e.value.end(), c->value.begin(), c->value.begin() + std::ptrdiff_t(3 * c->count));
          }));
  out.seconds = seconds_since(start);
  return out;
}

}  // namespace

EditUpdate compute_edit_update(const TransportRows& t, const EditData& edit, std::size_t keep) {
  return sparse_update(t, edit, keep, [&](SparseUpdate&, std::size_t row) {
    return SparseRow{t.index.data() + t.row_offset[row], t.value.data() + 3 * t.row_offset[row],
                     t.row_offset[row + 1] - t.row_offset[row]};
  });
}

EditUpdate compute_edit_update(const PackedRows& t, const EditData& edit, std::size_t keep) {
  return sparse_update(t, edit, keep, [&](SparseUpdate& worker, std::size_t row) { return worker.decode(t, row); });
}

}  // namespace icheat
