// Applying edit specifications (DESIGN §4): the spec read in order into vectors and prepared matrix edits, each
// edited row's pairs traced and their S and O derived and composed, constant rows and columns folded into vectors,
// and the rows assembled into the raw edit.
#include "edit/apply.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "core/error.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "edit/selection.h"
#include "shading/lighting.h"
#include "transport/transport.h"

namespace icheat {
namespace {

// Relative thresholds (DESIGN §4: never an absolute 0 test): a channel of transported
// light below 1e-6 of its row's largest, or a B below 1e-6 of the largest B, counts as 0.
constexpr double kRelativeEpsilon = 1e-6;

struct PairInfo {
  glm::dvec3 t{0.0}, t_unoccluded{0.0};
  float r = 0.0f;
  glm::vec3 wi{0.0f};
  int blocker_node = -1;
  bool contributes = false;
};

// A matrix edit with its selections evaluated once.
struct PreparedEdit {
  const EditStep* step;
  std::vector<float> wv, wg, occluder;  // occluder weight per node (remove_shadows)
  double b_eps = 0;                      // for `light`
  // The light a lighting-dependent edit sees (DESIGN §4): B' = s^g∘B + o^g with the gather vectors of the spec's
  // earlier edits, in spec order; empty when that is B itself. Later gather vectors act on what this edit made.
  std::vector<glm::vec3> light;
};

double largest_channel(const std::vector<glm::vec3>& values) {
  double largest = 0;
  for (auto& v : values) largest = std::max({largest, double(v.x), double(v.y), double(v.z)});
  return largest;
}

// The spec read in order: vector edits composed into the vectors, matrix edits prepared.
struct PreparedSpec {
  std::vector<PreparedEdit> matrix_edits;
  std::vector<glm::vec3> vs, vo, gs, go;
  bool any_view_vector = false, any_gather_vector = false, lighting_dependent = false;
  bool need_unoccluded = false;  // some matrix edit needs the blocker of occluded pairs
  std::vector<std::uint8_t> gather_selected;  // some matrix edit selects gather sample j: its pairs are traced
  double b_eps = 0;  // B below this counts as 0: relative to the largest B (per edit for an edit's own light)
};

// Values offered down a row or a column: one value, none yet, or several (or an offset).
struct Constancy {
  enum : std::uint8_t { kNone, kOne, kBroken } state = kNone;
  glm::vec3 value{0.0f};
  void offer(glm::vec3 v) {
    if (state == kNone) state = kOne, value = v;
    else if (state == kOne && v != value) state = kBroken;
  }
  void merge(const Constancy& other) {
    if (other.state == kBroken) state = kBroken;
    else if (other.state == kOne) offer(other.value);
  }
};

// A row's values while it is derived, dense over the gather samples (one per thread, reused row after row).
struct RowScratch {
  std::array<std::vector<double>, 3> d;       // D per channel
  std::array<std::vector<std::uint8_t>, 3> cares;  // 0 where T_c = 0: D_c is a don't-care
  std::vector<glm::vec3> o;
};

// One edited row's stored pairs and figures.
struct RowResult {
  std::vector<std::uint32_t> index;
  std::vector<float> d, o;
  std::uint64_t pairs = 0, unrepresentable = 0;
  double lost = 0, requested = 0;
  Constancy constancy;
};

std::string kind_name(Operation::Kind k) {
  switch (k) {
    case Operation::Kind::Scale: return "scale";
    case Operation::Kind::AddUnoccluded: return "add_unoccluded";
    case Operation::Kind::Hsv: return "hsv";
    case Operation::Kind::Gamma: return "gamma";
    case Operation::Kind::Falloff: return "falloff";
    case Operation::Kind::RemoveShadows: return "remove_shadows";
    case Operation::Kind::Directional: return "directional";
    case Operation::Kind::GatherVector: return "gather_vector";
    case Operation::Kind::ViewVector: return "view_vector";
  }
  return "?";
}

PreparedSpec prepare_spec(const EditSpec& spec, const ApplyInputs& in, const SelectionContext& context,
                          ApplyReport& report) {
  std::size_t n = in.views.samples.size(), m = in.gather.size();
  PreparedSpec p;
  p.vs.assign(n, glm::vec3(1.0f));
  p.vo.assign(n, glm::vec3(0.0f));
  p.gs.assign(m, glm::vec3(1.0f));
  p.go.assign(m, glm::vec3(0.0f));
  for (const auto& step : spec.edits) {
    nlohmann::json entry = {{"name", step.name}, {"operation", kind_name(step.op.kind)}};
    if (step.op.is_identity()) {
      entry["identity"] = true;
      report.edits.push_back(entry);
      continue;
    }
    PreparedEdit e{&step, {}, {}, {}, 0.0, {}};
    // Vector edits use only their own selection (eq. 5): view vectors the view selection,
    // gather vectors the gather selection.
    if (step.op.kind != Operation::Kind::GatherVector) e.wv = view_weights(step.view, context, in.views);
    if (step.op.kind != Operation::Kind::ViewVector) e.wg = gather_weights(step.gather, context, in.gather);
    auto count = [](const std::vector<float>& w) { return std::count_if(w.begin(), w.end(), [](float x) { return x > 0; }); };
    entry["view_samples_selected"] = e.wv.empty() ? 0 : count(e.wv);
    entry["gather_samples_selected"] = e.wg.empty() ? 0 : count(e.wg);
    if (step.op.kind == Operation::Kind::ViewVector) {
      // Compose in order: s = s2·s1, o = s2·o1 + o2, with s2 = 1 + w(s − 1), o2 = w·o.
      for (std::size_t i = 0; i < n; ++i) {
        if (e.wv[i] <= 0) continue;
        glm::vec3 s2 = 1.0f + e.wv[i] * (step.op.rgb - 1.0f), o2 = e.wv[i] * step.op.offset;
        p.vo[i] = s2 * p.vo[i] + o2;
        p.vs[i] = s2 * p.vs[i];
        p.any_view_vector = true;
      }
    } else if (step.op.kind == Operation::Kind::GatherVector) {
      for (std::size_t j = 0; j < m; ++j) {
        if (e.wg[j] <= 0) continue;
        glm::vec3 s2 = 1.0f + e.wg[j] * (step.op.rgb - 1.0f), o2 = e.wg[j] * step.op.offset;
        p.go[j] = s2 * p.go[j] + o2;
        p.gs[j] = s2 * p.gs[j];
        p.any_gather_vector = true;
      }
    } else {
      if (step.op.kind == Operation::Kind::RemoveShadows) e.occluder = node_weights(step.op.occluders, context);
      if (step.op.lighting_dependent() && p.any_gather_vector) {
        // Formed as relight forms B' (scale, then offset, in float), so the edit is exact for the light it shows.
        e.light = in.b;
        for (std::size_t j = 0; j < m; ++j) {
          e.light[j] *= p.gs[j];
          e.light[j] += p.go[j];
        }
        e.b_eps = kRelativeEpsilon * largest_channel(e.light);
      }
      p.lighting_dependent = p.lighting_dependent || step.op.lighting_dependent();
      p.need_unoccluded = p.need_unoccluded || step.op.needs_unoccluded();
      p.matrix_edits.push_back(std::move(e));
    }
    report.edits.push_back(entry);
  }
  p.b_eps = kRelativeEpsilon * largest_channel(in.b);
  p.gather_selected.assign(m, 0);
  for (std::size_t j = 0; j < m; ++j)
    for (const auto& e : p.matrix_edits) p.gather_selected[j] = p.gather_selected[j] || e.wg[j] > 0;
  return p;
}

// The pairs of view sample i with every gather sample some matrix edit selects: transport with and without
// visibility, and the blocking object where an edit needs it. Returns the row's largest transport channel.
double trace_row(const ApplyInputs& in, const PreparedSpec& spec, std::size_t i, std::vector<PairInfo>& pairs) {
  const ViewSample& v = in.views.samples[i];
  ShadingPoint p = make_shading_point(in.frame, v.surface, v.wo);
  double t_max = 0;
  for (std::size_t j = 0; j < pairs.size(); ++j) {
    PairInfo& pair = pairs[j];
    pair = PairInfo{};
    if (!spec.gather_selected[j]) continue;
    if (!unoccluded_pair_transport(p, in.gather, j, pair.t_unoccluded, pair.r, pair.wi)) continue;
    pair.contributes = true;
    glm::vec3 origin, direction;
    float length;
    bool open = true;
    if (in.frame.visibility_segment(v.surface.position, p.ng, in.gather.position[j], in.gather.normal[j], origin,
                                    direction, length)) {
      if (spec.need_unoccluded) {
        auto hit = in.frame.intersect({origin, direction}, 0.0f, length);
        if (hit) {
          open = false;
          pair.blocker_node = in.frame.surface(hit->triangle, hit->b1, hit->b2).node;
        }
      } else {
        open = !in.frame.occluded(origin, direction, 0.0f, length);
      }
    }
    pair.t = open ? pair.t_unoccluded : glm::dvec3(0.0);
    t_max = std::max({t_max, pair.t.x, pair.t.y, pair.t.z, pair.t_unoccluded.x, pair.t_unoccluded.y, pair.t_unoccluded.z});
  }
  return t_max;
}

// Every matrix edit applied to row i's traced pairs in spec order, each blended with its weight and composed with
// what came before (S = S2·S1, O = S2·O1 + O2). Offers the row's and the columns' values for constancy.
void derive_row(const ApplyInputs& in, const PreparedSpec& spec, std::size_t i, const std::vector<PairInfo>& pairs,
                double t_max, bool every_row_edited, std::vector<Constancy>& columns, RowScratch& row, RowResult& res) {
  std::size_t m = pairs.size();
  for (int c = 0; c < 3; ++c) {
    row.d[c].assign(m, 0.0);
    row.cares[c].assign(m, 1);
  }
  row.o.assign(m, glm::vec3(0.0f));
  bool dont_cares = false;
  // Row-relative thresholds for transport and, per light an edit sees, for transported light.
  auto thresholds = [&](const std::vector<glm::vec3>& light, double b_eps) {
    double tex_max = 0;
    for (std::size_t j = 0; j < m; ++j)
      if (pairs[j].contributes) {
        glm::dvec3 tex = pairs[j].t * glm::dvec3(light[j]);
        tex_max = std::max({tex_max, tex.x, tex.y, tex.z});
      }
    return DeriveThresholds{kRelativeEpsilon * t_max, kRelativeEpsilon * tex_max, b_eps, tex_max, double(in.gather.r_min)};
  };
  DeriveThresholds unedited = thresholds(in.b, spec.b_eps);
  std::vector<DeriveThresholds> eps(spec.matrix_edits.size(), unedited);
  for (std::size_t k = 0; k < eps.size(); ++k)
    if (!spec.matrix_edits[k].light.empty()) eps[k] = thresholds(spec.matrix_edits[k].light, spec.matrix_edits[k].b_eps);
  for (std::size_t j = 0; j < m; ++j) {
    const PairInfo& pair = pairs[j];
    if (!spec.gather_selected[j]) continue;  // no edit selects it: D = 0
    if (!pair.contributes) {  // T = 0 (back-facing): nothing to change, D free
      for (int c = 0; c < 3; ++c) row.cares[c][j] = 0;
      dont_cares = true;
      continue;
    }
    glm::dvec3 s(1.0), o(0.0), t = pair.t;
    bool touched = false;
    for (std::size_t q = 0; q < spec.matrix_edits.size(); ++q) {
      const PreparedEdit& e = spec.matrix_edits[q];
      double w = double(e.wv[i]) * double(e.wg[j]);
      if (w <= 0) continue;
      touched = true;
      PairSource source{t, glm::dvec3(e.light.empty() ? in.b[j] : e.light[j]), pair.t_unoccluded, double(pair.r), pair.wi,
                        e.occluder.empty() || pair.blocker_node < 0 ? 0.0 : double(e.occluder[std::size_t(pair.blocker_node)])};
      DerivedPair k = derive_scale_offset(e.step->op, source, eps[q]);
      for (int c = 0; c < 3; ++c) {
        res.requested += w * k.requested[c];
        if (k.lost[c] > 0) res.lost += w * k.lost[c];
      }
      res.unrepresentable += std::uint64_t(k.unrepresentable);
      // Blend with the weight, then compose with what came before.
      glm::dvec3 sw = 1.0 + w * (k.s - 1.0), ow = w * k.o;
      o = sw * o + ow;
      s = sw * s;
      t = sw * t + ow;
    }
    glm::dvec3 d = s - 1.0;
    glm::vec3 stored_d(d), stored_o(o);
    bool transports = pair.t != glm::dvec3(0.0);
    if (stored_o != glm::vec3(0.0f)) {
      res.constancy.state = Constancy::kBroken;
      if (every_row_edited) columns[j].state = Constancy::kBroken;
    } else if (transports) {
      res.constancy.offer(stored_d);
      if (every_row_edited) columns[j].offer(stored_d);
    }
    if (!touched) continue;
    ++res.pairs;
    row.o[j] = stored_o;
    for (int c = 0; c < 3; ++c) {
      row.d[c][j] = double(stored_d[c]);
      if (pair.t[c] == 0.0) row.cares[c][j] = 0, dont_cares = true;  // occluded: S changes nothing here
    }
  }
  if (dont_cares) {
    bool any_cared_change = false;
    for (int c = 0; c < 3 && !any_cared_change; ++c)
      for (std::size_t j = 0; j < m && !any_cared_change; ++j) any_cared_change = row.cares[c][j] && row.d[c][j] != 0.0;
    for (int c = 0; c < 3; ++c) {
      if (any_cared_change) fill_dont_cares(row.d[c], row.cares[c]);
      else  // nothing to be smooth with: no change
        for (std::size_t j = 0; j < m; ++j)
          if (!row.cares[c][j]) row.d[c][j] = 0.0;
    }
  }
  // Stored: the pairs with some change (D ≠ 0 or O ≠ 0), ascending.
  for (std::size_t j = 0; j < m; ++j) {
    glm::vec3 d(float(row.d[0][j]), float(row.d[1][j]), float(row.d[2][j]));
    if (d == glm::vec3(0.0f) && row.o[j] == glm::vec3(0.0f)) continue;
    res.index.push_back(std::uint32_t(j));
    for (int c = 0; c < 3; ++c) {
      res.d.push_back(d[c]);
      res.o.push_back(row.o[j][c]);
    }
  }
  // A row without offsets stores no O row: its zeros are freed now, not held until the assembly.
  if (std::all_of(res.o.begin(), res.o.end(), [](float x) { return x == 0.0f; })) res.o = {};
}

// Columns constant down every row (eq. 5) become gather vectors: (1+d)·T·(s^g B + o^g) = T·((1+d)s^g B + (1+d)o^g).
// Their entries are dropped from the rows (each is the column's value, or sits on T = 0).
void fold_constant_columns(const std::vector<Constancy>& columns, EditData& out, std::vector<RowResult>& results,
                           ApplyReport& report) {
  std::size_t m = out.gather_count;
  std::vector<std::uint8_t> folded_column(m, 0);
  for (std::size_t j = 0; j < columns.size(); ++j) {
    if (columns[j].state != Constancy::kOne || columns[j].value == glm::vec3(0.0f)) continue;
    if (out.gather_scale.empty()) {
      out.gather_scale.assign(m, glm::vec3(1.0f));
      out.gather_offset.assign(m, glm::vec3(0.0f));
    }
    out.gather_scale[j] *= 1.0f + columns[j].value;
    out.gather_offset[j] *= 1.0f + columns[j].value;
    folded_column[j] = 1;
    ++report.constant_columns;
  }
  if (report.constant_columns == 0) return;
  for (auto& res : results) {
    std::size_t kept = 0;
    for (std::size_t k = 0; k < res.index.size(); ++k) {
      if (folded_column[res.index[k]]) continue;
      res.index[kept] = res.index[k];
      for (int c = 0; c < 3; ++c) {
        res.d[3 * kept + std::size_t(c)] = res.d[3 * k + std::size_t(c)];
        if (!res.o.empty()) res.o[3 * kept + std::size_t(c)] = res.o[3 * k + std::size_t(c)];  // empty: no offsets
      }
      ++kept;
    }
    res.index.resize(kept);
    res.d.resize(3 * kept);
    if (!res.o.empty()) res.o.resize(3 * kept);
  }
}

// The rows assembled into out in row order, each row's result freed as it joins and the output reserved once, so
// the entries are not held twice over (4.7 GiB at 640x480 x 65536 when they were). A row's offsets were dropped
// when all were 0 (folding drops only columns whose O is 0), so a nonempty res.o holds some nonzero offset. Rows
// constant over every gather sample (and no column folded) become view scales (eq. 5).
void assemble_rows(const ApplyInputs& in, const std::vector<std::uint32_t>& rows, bool every_column_computed,
                   std::vector<RowResult>& results, EditData& out, ApplyReport& report) {
  std::size_t n = out.view_count;
  std::size_t d_entries = 0, o_entries = 0;
  for (const RowResult& res : results) {
    d_entries += res.index.size();
    if (!res.o.empty()) o_entries += res.index.size();
  }
  out.d.index.owned().reserve(d_entries);
  out.d.value.owned().reserve(3 * d_entries);
  out.o.index.owned().reserve(o_entries);
  out.o.value.owned().reserve(3 * o_entries);
  std::vector<std::pair<double, std::uint32_t>> worst;
  for (std::size_t r = 0; r < rows.size(); ++r) {
    RowResult& res = results[r];
    struct FreeOnExit {
      RowResult& res;
      ~FreeOnExit() { res.index = {}, res.d = {}, res.o = {}; }
    } free_on_exit{res};
    report.edited_pairs += res.pairs;
    report.unrepresentable_pairs += res.unrepresentable;
    report.unrepresentable_light += res.lost;
    report.requested_light += res.requested;
    if (res.lost > 0) worst.push_back({-res.lost, in.views.samples[rows[r]].pixel});
    if (res.index.empty()) continue;  // touched, but identity everywhere (or folded into columns): not stored
    if (every_column_computed && report.constant_columns == 0 && res.constancy.state == Constancy::kOne) {
      if (out.view_scale.empty()) {
        out.view_scale.assign(n, glm::vec3(1.0f));
        out.view_offset.assign(n, glm::vec3(0.0f));
      }
      out.view_scale[rows[r]] *= 1.0f + res.constancy.value;  // s^v ∘ Σ (1+d) T B' = (s^v (1+d)) ∘ Σ T B'
      ++report.constant_rows;
      continue;
    }
    out.rows.push_back(rows[r]);
    out.pixels.push_back(in.views.samples[rows[r]].pixel);
    out.d.append_row(res.index, res.d);
    // An O row is stored only when some offset is nonzero (then on D's index set): scale-type and most hue edits
    // have O = 0 everywhere, and its zeros were half of what compress-edits read.
    bool offsets = !res.o.empty();
    out.o.append_row(offsets ? res.index : std::vector<std::uint32_t>{}, offsets ? res.o : std::vector<float>{});
  }
  std::sort(worst.begin(), worst.end());
  for (std::size_t k = 0; k < std::min<std::size_t>(10, worst.size()); ++k) report.worst_pixels.push_back(worst[k].second);
}

}  // namespace

nlohmann::json ApplyReport::to_json() const {
  return {{"edits", edits},
          {"edited_pairs", edited_pairs},
          {"unrepresentable_pairs", unrepresentable_pairs},
          {"unrepresentable_light", unrepresentable_light},
          {"unrepresentable_fraction", requested_light > 0 ? unrepresentable_light / requested_light : 0.0},
          {"worst_pixels", worst_pixels},
          {"constant_rows_as_view_vectors", constant_rows},
          {"constant_columns_as_gather_vectors", constant_columns}};
}

EditData apply_edit_spec(const EditSpec& spec, const ApplyInputs& in, ApplyReport& report) {
  std::size_t n = in.views.samples.size(), m = in.gather.size();
  SelectionContext context{in.asset, in.frame, in.camera, in.frame.time(), spec.path, in.read_image};
  EditData out;
  out.view_count = n;
  out.gather_count = m;
  out.width = in.views.width;
  out.height = in.views.height;
  PreparedSpec prepared = prepare_spec(spec, in, context, report);
  if (prepared.any_view_vector) {
    out.view_scale = prepared.vs;
    out.view_offset = prepared.vo;
  }
  if (prepared.any_gather_vector) {
    out.gather_scale = prepared.gs;
    out.gather_offset = prepared.go;
  }
  out.header["lighting_dependent"] = prepared.lighting_dependent;

  // Rows any matrix edit touches.
  std::vector<std::uint32_t> rows;
  for (std::size_t i = 0; i < n; ++i)
    for (const auto& e : prepared.matrix_edits)
      if (e.wv[i] > 0) {
        rows.push_back(std::uint32_t(i));
        break;
      }
  // Constant rows and columns (eq. 5) become vectors. A pair whose transport is 0 may take any D (D∘T = 0), so
  // constancy is judged over the pairs with T ≠ 0, which only apply-edit sees (the edit file stores only the pairs
  // an edit changes). Row i folds into s^v_i when every gather sample is computed (some edit selects it), every O
  // is 0 and every D with T ≠ 0 is one value. Column j folds into s^g_j (and o^g_j) when every view sample is an
  // edited row and the same holds down the column. The outcome does not depend on the order rows are visited.
  bool every_column_computed = std::all_of(prepared.gather_selected.begin(), prepared.gather_selected.end(),
                                           [](std::uint8_t x) { return x != 0; });
  bool every_row_edited = rows.size() == n;
  PerThread<std::vector<Constancy>> column_constancy([&] { return std::vector<Constancy>(every_row_edited ? m : 0); });
  std::vector<RowResult> results(rows.size());
  Progress progress("edited rows", rows.size());
  parallel_chunks(rows.size(), 4, [&](std::size_t r0, std::size_t r1) {
    std::vector<PairInfo> pairs(m);
    RowScratch row;
    std::vector<Constancy>& columns = column_constancy.local();
    for (std::size_t r = r0; r < r1; ++r) {
      double t_max = trace_row(in, prepared, rows[r], pairs);
      derive_row(in, prepared, rows[r], pairs, t_max, every_row_edited, columns, row, results[r]);
    }
    progress.advance(r1 - r0);
  });
  progress.finish();
  std::vector<Constancy> columns(every_row_edited ? m : 0);
  for (const auto& local : column_constancy)
    for (std::size_t j = 0; j < columns.size(); ++j) columns[j].merge(local[j]);
  fold_constant_columns(columns, out, results, report);
  assemble_rows(in, rows, every_column_computed, results, out, report);
  for (float x : out.d.value)
    if (!std::isfinite(x)) throw RuntimeError(spec.path, "internal error: a non-finite scale was derived");
  for (float x : out.o.value)
    if (!std::isfinite(x)) throw RuntimeError(spec.path, "internal error: a non-finite offset was derived");
  return out;
}

glm::dvec3 edited_indirect_reference(const EditData& e, std::size_t view_index, const std::vector<glm::dvec3>& row,
                                     const std::vector<glm::vec3>& b) {
  std::size_t m = row.size();
  std::vector<glm::dvec3> bp(m);
  for (std::size_t j = 0; j < m; ++j) {
    glm::dvec3 s = e.gather_scale.empty() ? glm::dvec3(1.0) : glm::dvec3(e.gather_scale[j]);
    glm::dvec3 o = e.gather_offset.empty() ? glm::dvec3(0.0) : glm::dvec3(e.gather_offset[j]);
    bp[j] = s * glm::dvec3(b[j]) + o;
  }
  std::vector<glm::dvec3> t = row;
  auto it = std::lower_bound(e.rows.begin(), e.rows.end(), std::uint32_t(view_index));
  if (it != e.rows.end() && *it == view_index) {
    std::size_t r = std::size_t(it - e.rows.begin());
    if (e.wavelet) throw std::logic_error("edited_indirect_reference needs a sample-domain edit");
    for (std::uint64_t k = e.d.offset[r]; k < e.d.offset[r + 1]; ++k) {
      std::uint32_t j = e.d.index[k];
      t[j] += glm::dvec3(e.d.value[3 * k], e.d.value[3 * k + 1], e.d.value[3 * k + 2]) * row[j];
    }
    for (std::uint64_t k = e.o.offset[r]; k < e.o.offset[r + 1]; ++k)
      t[e.o.index[k]] += glm::dvec3(e.o.value[3 * k], e.o.value[3 * k + 1], e.o.value[3 * k + 2]);
  }
  glm::dvec3 sum(0.0);
  for (std::size_t j = 0; j < m; ++j) sum += t[j] * bp[j];
  glm::dvec3 vs = e.view_scale.empty() ? glm::dvec3(1.0) : glm::dvec3(e.view_scale[view_index]);
  glm::dvec3 vo = e.view_offset.empty() ? glm::dvec3(0.0) : glm::dvec3(e.view_offset[view_index]);
  return vs * sum + vo;
}

}  // namespace icheat
