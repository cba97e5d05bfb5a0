// Relighter: shading points made once, direct light, B(g) and its bounces, the products and the edit.
#include "relight/engine.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "core/parallel.h"
#include "core/rng.h"
#include "core/stopwatch.h"
#include "relight/gather_transfer.h"
#include "wavelet/haar.h"

namespace icheat {
namespace {

// Restores frame.lights when a scope that swapped in a subset of the lights ends (also on exceptions).
class LightsSwap {
 public:
  LightsSwap(SceneFrame& frame, std::vector<PunctualLight> lights) : frame_(frame), saved_(std::move(frame.lights)) {
    frame_.lights = std::move(lights);
  }
  ~LightsSwap() { frame_.lights = std::move(saved_); }
  LightsSwap(const LightsSwap&) = delete;
  LightsSwap& operator=(const LightsSwap&) = delete;

 private:
  SceneFrame& frame_;
  std::vector<PunctualLight> saved_;
};

}  // namespace

Relighter::Relighter(SceneFrame& frame, const GatherSet& gather, const ViewSet& views, const TransportRows& rows,
                     const EditData* edit, const RelightOptions& options, const PackedRows* packed)
    : frame_(frame), gather_(gather), views_(views), rows_(rows), packed_(packed), options_(options) {
  if (packed && (packed->rows() != rows.rows() || packed->coefficients() != rows.coefficients()))
    throw std::invalid_argument("Relighter: the packed rows are not the transport rows");
  if (!packed && rows.index.size() != rows.coefficients())
    throw std::invalid_argument("Relighter: the transport rows hold no coefficients and no packed rows are given");
  if (rows.row_begin != 0 || rows.rows() != views.samples.size() || rows.gather_count != gather.size())
    throw std::invalid_argument("Relighter: the transport rows do not cover the view set and gather set");
  if (edit && (edit->view_count != views.samples.size() || edit->gather_count != gather.size()))
    throw std::invalid_argument("Relighter: the edit does not fit the view set and gather set");
  std::size_t n = views.samples.size();
  points_.resize(n);
  emitted_.resize(n);
  parallel_chunks(n, 1024, [&](std::size_t i0, std::size_t i1) {
    for (std::size_t i = i0; i < i1; ++i) {
      points_[i] = make_shading_point(frame_, views_.samples[i].surface, views_.samples[i].wo);
      emitted_[i] = emitted_radiance(frame_, points_[i]);
    }
  });
  if (options.bounces != 0) {
    bounces_.emplace(GatherBounces::cached(frame, gather, options.bounce_keep, options.compact, options.bounce_cache,
                                           options.bounce_cache_key));
  }
  // Compact rows are made from the exact ones (the matrix update reads float T), once.
  if (!packed && options.compact && rows.haar_size <= kCompactMaxHaarSize) compact_t_ = compact_rows(rows);
  if (edit) use_edit(prepare_edit(edit));
}

std::shared_ptr<const PreparedEdit> Relighter::prepare_edit(const EditData* edit) const {
  if (!edit) return nullptr;
  if (edit->view_count != views_.samples.size() || edit->gather_count != gather_.size())
    throw std::invalid_argument("Relighter: the edit does not fit the view set and gather set");
  auto start = Clock::now();
  auto prepared = std::make_shared<PreparedEdit>();
  prepared->edit = edit;
  if (!edit->rows.empty()) {
    if (rows_.index.size() == rows_.coefficients()) {
      prepared->update = compute_edit_update(rows_, *edit, options_.edit_keep);
    } else {
      // Packed rows only: the update decodes each edited row as it reaches it.
      prepared->update = compute_edit_update(*packed_, *edit, options_.edit_keep);
    }
  }
  if (prepared->update && (compact_t_ || (packed_ && options_.compact))) prepared->compact = compact_rows(prepared->update->e);
  prepared->seconds = seconds_since(start);
  return prepared;
}

double Relighter::coefficient_bytes() const {
  if (packed_) return packed_->coefficients() ? 2.0 * double(packed_->words.size()) / double(packed_->coefficients()) : 2.0;
  return compact_t_ ? 8.0 : 16.0;
}

void Relighter::use_edit(std::shared_ptr<const PreparedEdit> edit) { edit_ = std::move(edit); }

std::vector<glm::vec3> Relighter::view_direct(const DirectOptions& options) const {
  std::vector<glm::vec3> out(views_.samples.size());
  parallel_chunks(out.size(), 256, [&](std::size_t i0, std::size_t i1) {
    for (std::size_t i = i0; i < i1; ++i) {
      // Keyed by pixel, so a view sample draws the same numbers whatever else the view set holds.
      Rng rng(options_.seed ^ 0x76696577646972ull, views_.samples[i].pixel);
      out[i] = direct_lighting(frame_, points_[i], rng, options);
    }
  });
  return out;
}

const Relighter::Direct& Relighter::emitter_direct(RelightTimings& timings) {
  if (emitter_direct_) return *emitter_direct_;
  Direct d;
  auto start = Clock::now();
  if (!frame_.emitters.empty() && options_.view_samples > 0) {
    DirectOptions o;
    o.emitter_samples = options_.view_samples;
    o.include_punctual = false;  // the punctual lights draw no numbers: these are the ones the whole estimate draws
    d.view = view_direct(o);
  }
  auto gathered = Clock::now();
  timings.direct += std::chrono::duration<double>(gathered - start).count();
  if (!frame_.emitters.empty() && options_.gather_samples > 0)
    d.gather = gather_direct_radiance(frame_, gather_, options_.gather_samples, options_.seed, false);
  timings.gather += seconds_since(gathered);
  emitter_direct_ = std::move(d);
  return *emitter_direct_;
}

Relighter::Direct Relighter::direct_from(const std::vector<PunctualLight>& lights, bool emitters,
                                         RelightTimings& timings) {
  const Direct* area = emitters ? &emitter_direct(timings) : nullptr;
  LightsSwap swap(frame_, lights);
  Direct d;
  auto start = Clock::now();
  DirectOptions o;
  o.include_emitters = false;
  // The punctual part, then the area part added to it: the order direct_lighting sums them in, so the same bits.
  d.view = view_direct(o);
  if (area && !area->view.empty())
    for (std::size_t i = 0; i < d.view.size(); ++i) d.view[i] += area->view[i];
  auto gathered = Clock::now();
  timings.direct += std::chrono::duration<double>(gathered - start).count();
  // With no area-light samples gather_direct_radiance sums the punctual lights alone.
  d.gather = gather_direct_radiance(frame_, gather_, 0, options_.seed);
  if (area && !area->gather.empty())
    for (std::size_t j = 0; j < d.gather.size(); ++j) d.gather[j] += area->gather[j];
  timings.gather += seconds_since(gathered);
  return d;
}

RelightImage Relighter::shade(const Direct& direct, RelightTimings timings) {
  auto product = [](const TransportRows& rows, const std::optional<CompactRows>& compact,
                    const std::vector<PackedCoefficient>& w) {
    return compact ? sparse_product(*compact, w) : sparse_product(rows, w);
  };
  auto transport_product = [&](const std::vector<PackedCoefficient>& w) {
    return packed_ ? sparse_product(*packed_, w) : product(rows_, compact_t_, w);
  };
  RelightImage img;
  img.coefficient_bytes = coefficient_bytes();
  img.emitted = emitted_;
  img.direct = direct.view;
  std::size_t M = rows_.haar_size, m = gather_.size();
  // Multi-bounce at the gather samples (GatherBounces, the iteration apply-edit derives on too).
  std::vector<glm::vec3> b = direct.gather;
  if (bounces_) {
    auto start = Clock::now();
    GatherBounces::Result r = bounces_->iterate(direct.gather, options_.bounces);
    b = std::move(r.b);
    img.bounces = r.bounces;
    img.coefficients_read += r.coefficients_read;
    timings.bounces += seconds_since(start);
  }
  img.gather_radiance = b;

  // B' = s^g∘B + o^g: the last bounce's source, the one the artist controls.
  auto start = Clock::now();
  const EditData* edit = edit_ ? edit_->edit : nullptr;
  bool gather_vectors = edit && (!edit->gather_scale.empty() || !edit->gather_offset.empty());
  auto wb = pack_coefficients(gather_vector_coefficients(b, M));
  std::vector<PackedCoefficient> wb_edited;
  if (gather_vectors) {
    std::vector<glm::vec3> edited = b;
    for (std::size_t j = 0; j < m; ++j) {
      if (!edit->gather_scale.empty()) edited[j] *= edit->gather_scale[j];
      if (!edit->gather_offset.empty()) edited[j] += edit->gather_offset[j];
    }
    wb_edited = pack_coefficients(gather_vector_coefficients(edited, M));
  }
  const std::vector<PackedCoefficient>& wb_prime = gather_vectors ? wb_edited : wb;
  auto transformed = Clock::now();
  timings.transform += std::chrono::duration<double>(transformed - start).count();

  img.indirect = transport_product(wb);
  img.coefficients_read += rows_.coefficients();
  if (gather_vectors) {
    img.edited_indirect = transport_product(wb_prime);
    img.coefficients_read += rows_.coefficients();
  } else {
    img.edited_indirect = img.indirect;
  }
  auto multiplied = Clock::now();
  timings.product += std::chrono::duration<double>(multiplied - transformed).count();

  if (edit) {
    if (edit_->update) {
      const EditUpdate& update = *edit_->update;
      auto e = product(update.e, edit_->compact, wb_prime);
      img.coefficients_read += update.e.index.size();
      for (std::size_t r = 0; r < e.size(); ++r) img.edited_indirect[update.view_rows[r]] += e[r];
    }
    if (!edit->view_scale.empty())
      for (std::size_t i = 0; i < img.edited_indirect.size(); ++i) img.edited_indirect[i] *= edit->view_scale[i];
    if (!edit->view_offset.empty())
      for (std::size_t i = 0; i < img.edited_indirect.size(); ++i) img.edited_indirect[i] += edit->view_offset[i];
  }
  timings.edit_product += seconds_since(multiplied);
  img.timings = timings;
  return img;
}

RelightImage Relighter::relight() {
  RelightTimings timings;
  Direct d = direct_from(frame_.lights, true, timings);
  return shade(d, timings);
}

void Relighter::hold_all_lights_but(std::size_t light) {
  if (light >= frame_.lights.size()) throw std::invalid_argument("hold_all_lights_but: no such light");
  std::vector<PunctualLight> others;
  for (std::size_t k = 0; k < frame_.lights.size(); ++k)
    if (k != light) others.push_back(frame_.lights[k]);
  RelightTimings unused;
  held_ = direct_from(others, true, unused);
  swept_ = light;
}

RelightImage Relighter::relight_swept() {
  if (!swept_) throw std::logic_error("relight_swept: call hold_all_lights_but first");
  RelightTimings timings;
  Direct d = direct_from({frame_.lights[*swept_]}, false, timings);
  // Summing cached and fresh parts is part of B(g) and direct light: time it with them.
  auto start = Clock::now();
  for (std::size_t i = 0; i < d.view.size(); ++i) d.view[i] += held_.view[i];
  for (std::size_t j = 0; j < d.gather.size(); ++j) d.gather[j] += held_.gather[j];
  timings.gather += seconds_since(start);
  return shade(d, timings);
}


nlohmann::json relight_image_means(const RelightImage& img) {
  auto mean = [](const std::vector<glm::vec3>& v) {
    double s = 0;
    for (const auto& x : v) s += double(x.x) + double(x.y) + double(x.z);
    return v.empty() ? 0.0 : s / (3.0 * double(v.size()));
  };
  double beauty = mean(img.emitted) + mean(img.direct) + mean(img.edited_indirect);
  return {{"beauty", beauty},
          {"emitted", mean(img.emitted)},
          {"direct", mean(img.direct)},
          {"indirect", mean(img.indirect)},
          {"edited_indirect", mean(img.edited_indirect)}};
}

}  // namespace icheat
