// Keyframe edits reprojected and interpolated: spatial weights from ViewSampleLocator, temporal
// weights from key_weights, sums of Haar coefficient rows, a top-K cull of each sum.
#include "render/interp_keys.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <numeric>
#include <span>

#include "core/error.h"
#include "core/parallel.h"
#include "render/edit_field.h"
#include "wavelet/haar.h"

namespace icheat {

std::vector<std::pair<std::size_t, double>> key_weights(const std::vector<int>& frames, int frame, KeyInterpolation interp) {
  if (frames.empty()) throw std::logic_error("key_weights needs a key");
  std::size_t last = frames.size() - 1;
  if (frame <= frames.front()) return {{0, 1.0}};
  if (frame >= frames.back()) return {{last, 1.0}};
  std::size_t b = std::size_t(std::upper_bound(frames.begin(), frames.end(), frame) - frames.begin());
  std::size_t a = b - 1;
  if (frames[a] == frame) return {{a, 1.0}};
  double t = double(frame - frames[a]) / double(frames[b] - frames[a]);
  if (interp == KeyInterpolation::Linear) return {{a, 1.0 - t}, {b, t}};
  // Uniform Catmull-Rom in key index through p1 = key a and p2 = key b; the end keys stand in
  // for missing neighbours (a clamped spline), so weights still sum to 1.
  double t2 = t * t, t3 = t2 * t;
  double w[4] = {0.5 * (-t3 + 2 * t2 - t), 0.5 * (3 * t3 - 5 * t2 + 2), 0.5 * (-3 * t3 + 4 * t2 + t), 0.5 * (t3 - t2)};
  std::size_t key[4] = {a == 0 ? 0 : a - 1, a, b, std::min(b + 1, last)};
  std::map<std::size_t, double> sum;
  for (int k = 0; k < 4; ++k) sum[key[k]] += w[k];
  std::vector<std::pair<std::size_t, double>> out;
  for (auto [k, v] : sum)
    if (v != 0.0) out.emplace_back(k, v);
  return out;
}

namespace {

struct Neighbour {
  std::uint32_t view;
  double weight;
};

// One key made ready for lookups on the frame.
struct PreparedKey {
  const InterpKey* key;
  std::unique_ptr<ViewSampleLocator> locator;
  std::vector<std::int32_t> row_of_view;
};

// The key samples a frame view sample interpolates in one key; empty when the key has no
// counterpart for it (it was hidden or off screen there).
std::vector<Neighbour> locate(const PreparedKey& k, const ViewSample& v) {
  const EditViewSamples& kv = k.key->edit->views;
  // The same surface point sampled again (the key's own frame): that sample alone, exactly.
  auto it = std::lower_bound(kv.pixel.begin(), kv.pixel.end(), v.pixel);
  if (it != kv.pixel.end() && *it == v.pixel) {
    std::size_t u = std::size_t(it - kv.pixel.begin());
    if (kv.triangle[u] == v.surface.triangle && kv.bary[u] == v.bary) return {{std::uint32_t(u), 1.0}};
  }
  ViewNeighbours near = k.locator->nearest(v.surface);
  if (near.count == 0 || !near.compatible) return {};
  float spacing = k.locator->spacing(near.view[0]);
  if (!(near.distance <= kCounterpartSpacings * spacing)) return {};
  std::vector<Neighbour> out;
  for (int n = 0; n < near.count; ++n) out.push_back({near.view[std::size_t(n)], double(near.weight[std::size_t(n)])});
  return out;
}

struct Entry {
  std::uint32_t index;
  glm::dvec3 value;
};

struct CulledRgbRow {
  std::vector<std::uint32_t> index;
  std::vector<float> value;
  glm::vec3 error{0.0f};
};

// Sums entries of equal index (in the order given, so the result never depends on threads)
// and keeps the `keep` of largest combined RGB energy (ties to the lower index; 0: every
// nonzero), in ascending index; the error is the dropped and rounded share of the row's L2 norm.
CulledRgbRow cull(std::vector<Entry>& entries, std::size_t keep, bool half_storage) {
  std::stable_sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) { return a.index < b.index; });
  std::vector<Entry> row;
  for (const Entry& e : entries) {
    if (!row.empty() && row.back().index == e.index) row.back().value += e.value;
    else row.push_back(e);
  }
  if (keep == 0)
    row.erase(std::remove_if(row.begin(), row.end(), [](const Entry& e) { return e.value == glm::dvec3(0.0); }), row.end());
  glm::dvec3 total(0.0), dropped(0.0);
  for (const Entry& e : row) total += e.value * e.value;
  if (keep > 0 && row.size() > keep) {
    auto energy = [](const Entry& e) { return glm::dot(e.value, e.value); };
    std::nth_element(row.begin(), row.begin() + std::ptrdiff_t(keep), row.end(), [&](const Entry& a, const Entry& b) {
      double ea = energy(a), eb = energy(b);
      return ea != eb ? ea > eb : a.index < b.index;
    });
    for (auto it = row.begin() + std::ptrdiff_t(keep); it != row.end(); ++it) dropped += it->value * it->value;
    row.resize(keep);
    std::sort(row.begin(), row.end(), [](const Entry& a, const Entry& b) { return a.index < b.index; });
  }
  CulledRgbRow out;
  glm::dvec3 rounding(0.0);
  for (const Entry& e : row) {
    out.index.push_back(e.index);
    for (int c = 0; c < 3; ++c) {
      float f = float(e.value[c]);
      out.value.push_back(f);
      rounding[c] += (double(f) - e.value[c]) * (double(f) - e.value[c]);
    }
  }
  if (half_storage) {
    std::array<double, 3> change = round_row_to_storage(out.value);
    for (int c = 0; c < 3; ++c) rounding[c] += change[std::size_t(c)];
  }
  for (int c = 0; c < 3; ++c)
    out.error[c] = total[c] > 0 ? float(std::sqrt((dropped[c] + rounding[c]) / total[c])) : 0.0f;
  return out;
}

void add_row(std::vector<Entry>& out, const SparseRgbRows& rows, std::int32_t r, double w) {
  for (std::uint64_t k = rows.offset[std::size_t(r)]; k < rows.offset[std::size_t(r) + 1]; ++k) {
    const float* v = rows.value.data() + 3 * k;
    out.push_back({rows.index[k], w * glm::dvec3(v[0], v[1], v[2])});
  }
}

struct SampleResult {
  bool edited = false;
  CulledRgbRow d, o;
  glm::vec3 view_scale{1.0f}, view_offset{0.0f};
  std::uint8_t disocclusion = 0;
};

}  // namespace

EditData interpolate_keys(const SceneFrame& frame, const GatherSet& gather, const ViewSet& views, int frame_number,
                          const std::vector<InterpKey>& keys_in, const InterpKeysOptions& options, nlohmann::json& report) {
  auto start = std::chrono::steady_clock::now();
  if (keys_in.empty()) throw std::logic_error("interpolate_keys needs a key");
  std::size_t m = gather.size(), n = views.samples.size();
  std::vector<const InterpKey*> keys;
  for (const InterpKey& k : keys_in) {
    const EditData& e = *k.edit;
    if (!e.wavelet) throw InputError(k.path, "is a raw edit; interp-keys takes compressed edits (.cedit)");
    if (e.views.empty())
      throw InputError(k.path, "carries no view samples (made before container 1.2): re-run compress-edits");
    if (e.gather_count != m || e.haar_size != haar_size(m))
      throw InputError(k.path, "was made for " + std::to_string(e.gather_count) + " gather samples, the gather set has " +
                                   std::to_string(m));
    keys.push_back(&k);
  }
  std::stable_sort(keys.begin(), keys.end(), [](const InterpKey* a, const InterpKey* b) { return a->frame < b->frame; });
  std::vector<int> frames;
  for (std::size_t k = 0; k < keys.size(); ++k) {
    if (k && keys[k]->frame == keys[k - 1]->frame)
      throw InputError(keys[k]->path, "is a key for frame " + std::to_string(keys[k]->frame) + ", as is " + keys[k - 1]->path);
    frames.push_back(keys[k]->frame);
  }
  auto weights = key_weights(frames, frame_number, options.interp);
  // Smooth weights fall back to the linear bracket where one of the four keys misses a sample.
  auto fallback = key_weights(frames, frame_number, KeyInterpolation::Linear);
  std::vector<std::unique_ptr<PreparedKey>> prepared(keys.size());
  for (const auto* set : {&weights, &fallback})
    for (auto [k, w] : *set) {
      if (prepared[k]) continue;
      auto p = std::make_unique<PreparedKey>();
      p->key = keys[k];
      p->locator = std::make_unique<ViewSampleLocator>(frame, keys[k]->edit->views, keys[k]->path);
      p->row_of_view.assign(keys[k]->edit->view_count, -1);
      for (std::size_t r = 0; r < keys[k]->edit->rows.size(); ++r) p->row_of_view[keys[k]->edit->rows[r]] = std::int32_t(r);
      prepared[k] = std::move(p);
    }
  bool any_view_vectors = false;
  for (const auto& p : prepared)
    if (p && (!p->key->edit->view_scale.empty() || !p->key->edit->view_offset.empty())) any_view_vectors = true;

  std::vector<SampleResult> results(n);
  parallel_chunks(n, 256, [&](std::size_t i0, std::size_t i1) {
    std::vector<Entry> d, o;
    for (std::size_t i = i0; i < i1; ++i) {
      const ViewSample& v = views.samples[i];
      SampleResult& res = results[i];
      std::vector<std::vector<Neighbour>> found(keys.size());
      std::vector<bool> looked(keys.size(), false);
      auto neighbours = [&](std::size_t k) -> const std::vector<Neighbour>& {
        if (!looked[k]) {
          found[k] = locate(*prepared[k], v);
          looked[k] = true;
        }
        return found[k];
      };
      const auto* use = &weights;
      bool complete = true;
      for (auto [k, w] : weights) complete = complete && !neighbours(k).empty();
      if (!complete && options.interp == KeyInterpolation::Smooth) use = &fallback;
      // Keys without a counterpart give their weight to those with one (disocclusion).
      double kept_weight = 0.0;
      int missing = 0;
      for (auto [k, w] : *use) {
        if (neighbours(k).empty()) ++missing;
        else kept_weight += w;
      }
      if (missing == int(use->size()) || kept_weight == 0.0) {
        res.disocclusion = EditData::kNoKey;
        continue;
      }
      res.disocclusion = std::uint8_t(missing);
      double renorm = missing ? 1.0 / kept_weight : 1.0;
      d.clear();
      o.clear();
      glm::dvec3 s(0.0), off(0.0);
      for (auto [k, wt] : *use) {
        const EditData& e = *keys[k]->edit;
        for (const Neighbour& nb : neighbours(k)) {
          double w = wt * renorm * nb.weight;
          std::int32_t r = prepared[k]->row_of_view[nb.view];
          if (r >= 0) {
            add_row(d, e.d, r, w);
            add_row(o, e.o, r, w);
            res.edited = true;
          }
          s += w * glm::dvec3(e.view_scale.empty() ? glm::vec3(1.0f) : e.view_scale[nb.view]);
          off += w * glm::dvec3(e.view_offset.empty() ? glm::vec3(0.0f) : e.view_offset[nb.view]);
        }
      }
      res.view_scale = glm::vec3(s);
      res.view_offset = glm::vec3(off);
      if (res.edited) {
        res.d = cull(d, options.keep, options.half_storage);
        res.o = cull(o, options.keep, options.half_storage);
      }
    }
  });

  EditData out;
  out.wavelet = true;
  out.half_storage = options.half_storage;
  out.view_count = n;
  out.gather_count = m;
  out.haar_size = haar_size(m);
  out.width = views.width;
  out.height = views.height;
  out.views = edit_view_samples(views);
  out.disocclusion.resize(n);
  if (any_view_vectors) {
    out.view_scale.resize(n);
    out.view_offset.resize(n);
  }
  std::size_t partial = 0, none = 0;
  double max_err = 0, sum_err = 0;
  std::size_t err_count = 0;
  for (std::size_t i = 0; i < n; ++i) {
    SampleResult& r = results[i];
    out.disocclusion[i] = r.disocclusion;
    if (r.disocclusion == EditData::kNoKey) ++none;
    else if (r.disocclusion > 0) ++partial;
    if (any_view_vectors) {
      out.view_scale[i] = r.view_scale;
      out.view_offset[i] = r.view_offset;
    }
    if (!r.edited) continue;
    out.rows.push_back(std::uint32_t(i));
    out.pixels.push_back(views.samples[i].pixel);
    out.d.append_row(r.d.index, r.d.value, r.d.error);
    out.o.append_row(r.o.index, r.o.value, r.o.error);
    for (const CulledRgbRow* row : {&r.d, &r.o})
      for (int c = 0; c < 3; ++c) {
        max_err = std::max(max_err, double(row->error[c]));
        sum_err += row->error[c];
        ++err_count;
      }
  }
  // Gather vectors act on columns, the same surface points in every frame: time weights only.
  auto blend = [&](auto member, glm::vec3 identity) {
    std::vector<glm::vec3> v;
    bool any = false;
    for (auto [k, w] : weights) any = any || !(keys[k]->edit->*member).empty();
    if (!any) return v;
    v.assign(m, glm::vec3(0.0f));
    for (std::size_t j = 0; j < m; ++j) {
      glm::dvec3 sum(0.0);
      for (auto [k, w] : weights) {
        const auto& src = keys[k]->edit->*member;
        sum += w * glm::dvec3(src.empty() ? identity : src[j]);
      }
      v[j] = glm::vec3(sum);
    }
    return v;
  };
  out.gather_scale = blend(&EditData::gather_scale, glm::vec3(1.0f));
  out.gather_offset = blend(&EditData::gather_offset, glm::vec3(0.0f));

  nlohmann::json key_list = nlohmann::json::array();
  for (auto [k, w] : weights) key_list.push_back({{"key", keys[k]->path}, {"frame", keys[k]->frame}, {"weight", w}});
  std::size_t coefficients = out.d.index.size() + out.o.index.size();
  report = {{"frame", frame_number},
            {"keys", key_list},
            {"rows", out.rows.size()},
            {"coefficients", coefficients},
            {"max_row_error", max_err},
            {"mean_row_error", err_count ? sum_err / double(err_count) : 0.0},
            {"view_samples", n},
            // Samples some interpolated key had no counterpart for (the others' rows taken), and none had (no edit).
            {"disoccluded_in_some_keys", partial},
            {"disoccluded_in_all_keys", none},
            {"seconds", std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()}};
  return out;
}

}  // namespace icheat
