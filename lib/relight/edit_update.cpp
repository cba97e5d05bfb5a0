// The matrix update: the sparse product over D's breakpoints, and the dense reference (rows rebuilt, combined per
// channel, transformed and culled again).
#include "relight/edit_update.h"

#include <algorithm>
#include <cmath>
#include <glm/glm.hpp>
#include <stdexcept>

#include "core/error.h"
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

// Both updates' precondition: the edit's rows and columns are the transport's.
void check_edit_fits(const TransportRows& t, const EditData& edit) {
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

struct Event {
  std::uint32_t at;
  glm::dvec3 step;
};

// One sparse RGB row: `count` coefficients (Haar indices, or sample columns) with values value[3k .. 3k+3).
struct SparseRow {
  const std::uint32_t* index = nullptr;
  const float* value = nullptr;
  std::size_t count = 0;
  glm::dvec3 at(std::size_t e) const { return {value[3 * e], value[3 * e + 1], value[3 * e + 2]}; }
};

// Per thread: the row's coefficients accumulate in an M-sized array of which only the touched slots are read and
// reset, so a row costs what it touches, never O(M).
class SparseUpdate {
 public:
  SparseUpdate(std::size_t m, std::size_t size) : m_(m), size_(size), acc_(size), touched_flag_(size, 0) {
    while ((std::size_t(1) << levels_) < size_) ++levels_;
    inv_sqrt_width_.resize(std::size_t(levels_) + 1);
    for (int l = 0; l <= levels_; ++l) inv_sqrt_width_[std::size_t(l)] = 1.0 / std::sqrt(double(size_ >> l));
    ones_.at = {0, std::uint32_t(m)};
    ones_.value = {glm::dvec3(1.0), glm::dvec3(0.0)};
  }

  // E = D∘T + O for one row, culled into `out`. `wavelet`: D and O are Haar rows; otherwise sample-domain rows.
  void row(SparseRow t, SparseRow d, SparseRow o, bool wavelet, std::size_t keep, CulledRow& out) {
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
    cull(keep, out);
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

  // The steps of a Haar row's basis functions, at its breakpoints below m.
  void push_steps(std::uint32_t k, const glm::dvec3& v) {
    Support s = support(k);
    glm::dvec3 step = v * s.height;
    if (s.begin < m_) events_.push_back({std::uint32_t(s.begin), step});
    if (s.middle < m_ && s.middle < s.end) events_.push_back({std::uint32_t(s.middle), -2.0 * step});
    if (s.end < m_) events_.push_back({std::uint32_t(s.end), step});
  }

  // Sorted events summed into pieces over [0, m): a breakpoint only where the value changes, then 0 from m on.
  void steps_from_events(Steps& out) {
    std::sort(events_.begin(), events_.end(), [](const Event& a, const Event& b) { return a.at < b.at; });
    out.at.clear();
    out.value.clear();
    glm::dvec3 run(0.0), previous(0.0);
    for (std::size_t e = 0; e < events_.size();) {
      std::uint32_t p = events_[e].at;
      for (; e < events_.size() && events_[e].at == p; ++e) run += events_[e].step;
      if (run != previous) {
        out.at.push_back(p);
        out.value.push_back(run);
        previous = run;
      }
    }
    if (previous != glm::dvec3(0.0)) {
      out.at.push_back(std::uint32_t(m_));
      out.value.push_back(glm::dvec3(0.0));
    }
    events_.clear();
  }

  void steps_from_haar(SparseRow r, Steps& out) {
    events_.clear();
    for (std::size_t e = 0; e < r.count; ++e) push_steps(r.index[e], r.at(e));
    steps_from_events(out);
  }

  void steps_from_samples(SparseRow r, Steps& out) {
    events_.clear();
    for (std::size_t e = 0; e < r.count; ++e) {
      if (r.index[e] >= m_) throw std::invalid_argument("compute_edit_update: sample column beyond the gather set");
      glm::dvec3 v = r.at(e);
      events_.push_back({r.index[e], v});
      events_.push_back({r.index[e] + 1, -v});
    }
    steps_from_events(out);
  }

  void add(std::size_t k, const glm::dvec3& v) {
    if (!touched_flag_[k]) {
      touched_flag_[k] = 1;
      touched_.push_back(std::uint32_t(k));
      acc_[k] = v;
    } else {
      acc_[k] += v;
    }
  }

  // The Haar coefficients of J·H(x − p), H the unit step: the scaling function's J·(M − p)/√M and, on each support
  // [b, b + w) with p strictly inside, J·(b − p)/√w left of the middle and −J·(b + w − p)/√w from it on.
  void add_jump(std::size_t p, const glm::dvec3& jump) {
    if (p >= size_) return;
    add(0, jump * (double(size_ - p) * inv_sqrt_width_[0]));
    if (p == 0) return;
    std::size_t lowest = p & (~p + 1);
    for (int l = 0; l < levels_; ++l) {
      std::size_t w = size_ >> l;
      if (w <= lowest) break;  // p is a multiple of w here and at every finer level
      std::size_t b = p & ~(w - 1);
      double c = p - b < w / 2 ? -double(p - b) : -double(b + w - p);
      add((std::size_t(1) << l) + p / w, jump * (c * inv_sqrt_width_[std::size_t(l)]));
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
    std::uint32_t first = d.at.front(), last = d.at.back();
    events_.clear();
    // Rows are in ascending index order, so within a level the supports advance left to right and one cursor walks
    // d's breakpoints; it restarts whenever a support begins left of the previous one (a new level, or any order).
    std::size_t q = 0, previous_begin = 0;
    for (std::size_t e = 0; e < x.count; ++e) {
      std::uint32_t k = x.index[e];
      Support s = support(k);
      if (s.begin < previous_begin) q = 0;
      previous_begin = s.begin;
      if (s.begin >= last || s.end <= first) continue;  // d is 0 on the whole support
      while (q < d.at.size() && d.at[q] <= s.begin) ++q;  // d.at[q] is the first breakpoint after begin
      if (q < d.at.size() && d.at[q] < s.end) {
        push_steps(k, x.at(e));
        continue;
      }
      if (q == 0) continue;  // before d's first breakpoint: 0
      const glm::dvec3& dv = d.value[q - 1];
      if (dv != glm::dvec3(0.0)) add(k, dv * x.at(e));
    }
    if (events_.empty()) return;
    std::sort(events_.begin(), events_.end(), [](const Event& a, const Event& b) { return a.at < b.at; });
    glm::dvec3 xs(0.0), dv(0.0), g_previous(0.0);
    std::size_t e = 0;
    q = 0;
    while (true) {
      std::uint32_t p = last;
      if (e < events_.size()) p = std::min(p, events_[e].at);
      if (q < d.at.size()) p = std::min(p, d.at[q]);
      for (; e < events_.size() && events_[e].at == p; ++e) xs += events_[e].step;
      for (; q < d.at.size() && d.at[q] == p; ++q) dv = d.value[q];
      glm::dvec3 g = dv * xs;
      if (g != g_previous) {
        add_jump(p, g - g_previous);
        g_previous = g;
      }
      if (p >= last) break;
    }
    events_.clear();
  }

  // The `keep` coefficients of largest combined energy, ties to the lower index, in ascending order (DESIGN §5),
  // with the report CulledRow describes; every touched slot is reset.
  void cull(std::size_t keep, CulledRow& out) {
    entries_.clear();
    std::array<double, 3> total{};
    for (std::uint32_t k : touched_) {
      const glm::dvec3& v = acc_[k];
      double energy = v.x * v.x + v.y * v.y + v.z * v.z;
      for (int c = 0; c < 3; ++c) total[std::size_t(c)] += v[c] * v[c];
      if (energy > 0) entries_.push_back({energy, k});
    }
    for (double t : total)
      if (!std::isfinite(t)) {
        reset();
        throw RuntimeError("matrix update", "an edited row's energy is not finite");
      }
    auto better = [](const Entry& a, const Entry& b) { return a.energy > b.energy || (a.energy == b.energy && a.index < b.index); };
    std::size_t n = entries_.size();
    if (keep > 0 && n > keep) {
      std::nth_element(entries_.begin(), entries_.begin() + std::ptrdiff_t(keep), entries_.end(), better);
      n = keep;
    }
    std::sort(entries_.begin(), entries_.begin() + std::ptrdiff_t(n),
              [](const Entry& a, const Entry& b) { return a.index < b.index; });
    out.index.resize(n);
    out.value.resize(3 * n);
    out.total_energy = out.kept_energy = out.relative_error = out.stored_error = {};
    std::array<double, 3> rounding{};
    for (std::size_t i = 0; i < n; ++i) {
      std::uint32_t k = entries_[i].index;
      out.index[i] = k;
      for (int c = 0; c < 3; ++c) {
        double x = acc_[k][c];
        float stored = float(x);
        out.value[3 * i + std::size_t(c)] = stored;
        out.kept_energy[std::size_t(c)] += x * x;
        rounding[std::size_t(c)] += (x - double(stored)) * (x - double(stored));
      }
    }
    for (int c = 0; c < 3; ++c) {
      std::size_t ch = std::size_t(c);
      // total − kept is off by the summation error; trusted only far above it, else the dropped ones are summed.
      double dropped = total[ch] - out.kept_energy[ch];
      if (!(dropped > 1e-6 * total[ch])) {
        dropped = 0.0;
        for (std::size_t i = n; i < entries_.size(); ++i) dropped += acc_[entries_[i].index][c] * acc_[entries_[i].index][c];
      }
      out.total_energy[ch] = total[ch];
      out.relative_error[ch] = total[ch] > 0 ? std::sqrt(std::max(0.0, dropped) / total[ch]) : 0.0;
      out.stored_error[ch] = total[ch] > 0 ? std::sqrt(std::max(0.0, dropped + rounding[ch]) / total[ch]) : 0.0;
    }
    reset();
  }

  void reset() {
    for (std::uint32_t k : touched_) touched_flag_[k] = 0;
    touched_.clear();
  }

  struct Entry {
    double energy;
    std::uint32_t index;
  };
  std::size_t m_, size_;
  int levels_ = 0;
  std::vector<double> inv_sqrt_width_;
  std::vector<glm::dvec3> acc_;
  std::vector<std::uint8_t> touched_flag_;
  std::vector<std::uint32_t> touched_;
  std::vector<Event> events_;
  std::vector<Entry> entries_;
  Steps d_steps_, o_steps_, ones_;
};

}  // namespace

EditUpdate compute_edit_update(const TransportRows& t, const EditData& edit, std::size_t keep) {
  auto start = Clock::now();
  std::size_t m = t.gather_count, rows = edit.rows.size();
  check_edit_fits(t, edit);
  EditUpdate out;
  out.view_rows = edit.rows;
  std::vector<CulledRow> culled(rows);
  PerThread<SparseUpdate> workers([&] { return SparseUpdate(m, t.haar_size); });
  auto sparse = [](const SparseRgbRows& s, std::size_t r) {
    return SparseRow{s.index.data() + s.offset[r], s.value.data() + 3 * s.offset[r], s.offset[r + 1] - s.offset[r]};
  };
  parallel_chunks(rows, 16, [&](std::size_t r0, std::size_t r1) {
    SparseUpdate& worker = workers.local();
    for (std::size_t r = r0; r < r1; ++r) {
      std::size_t i = edit.rows[r];
      if (i < t.row_begin || i - t.row_begin >= t.rows())
        throw std::invalid_argument("compute_edit_update: edited row outside the transport rows");
      std::size_t row = i - t.row_begin;
      SparseRow t_row{t.index.data() + t.row_offset[row], t.value.data() + 3 * t.row_offset[row],
                      t.row_offset[row + 1] - t.row_offset[row]};
      SparseRow o_row = sparse(edit.o, r);
      worker.row(t_row, sparse(edit.d, r), o_row, edit.wavelet, edit_row_keep(keep, t_row.count, o_row.count),
                 culled[r]);
    }
  });
  out.e = assemble_culled_rows(culled, m, t.haar_size);
  out.seconds = seconds_since(start);
  return out;
}

}  // namespace icheat
