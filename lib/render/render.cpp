// The direct preview and the reference path tracer.
#include "render/render.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>

#include "core/parallel.h"
#include "core/progress.h"
#include "core/rng.h"
#include "render/edit_field.h"
#include "render/final_gather.h"
#include "shading/bsdf_sampling.h"
#include "shading/lighting.h"

namespace icheat {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

bool finite3(glm::vec3 v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

float power_heuristic(float a, float b) {
  float a2 = a * a, b2 = b * b;
  return a2 + b2 > 0 ? a2 / (a2 + b2) : 0.0f;
}

struct PathRadiance {
  glm::vec3 emitted{0.0f}, direct{0.0f}, indirect{0.0f};
  glm::vec3 edited_indirect{0.0f};  // with an edit
};

// Adds `value` (carried after `reflections` reflections) to the right layer.
void accumulate(PathRadiance& out, int reflections, glm::vec3 value) {
  if (reflections == 0) out.emitted += value;
  else if (reflections == 1) out.direct += value;
  else out.indirect += value;
}

// One path from the camera. `max_reflections` = max_bounces + 1, or INT_MAX. With `edit`, the
// indirect light is also summed edited (edited_indirect); the random numbers drawn are the same.
PathRadiance trace_path(const SceneFrame& frame, Ray ray, Rng& rng, int max_reflections, int roulette_start,
                        const EditField* edit = nullptr) {
  PathRadiance out;
  glm::vec3 throughput(1.0f);
  EditReceiver receiver;
  glm::vec3 transfer(1.0f);  // S(v, g(y)) ∘ s^g on everything leaving the second vertex y
  auto add = [&](int reflections, glm::vec3 value) {
    accumulate(out, reflections, value);
    if (edit && reflections >= 2) out.edited_indirect += transfer * value;
  };
  float previous_bsdf_pdf = 0.0f;  // 0 after the camera: emission is seen without MIS
  for (int depth = 0;; ++depth) {
    auto hit = frame.intersect(ray, 0.0f, kInf);
    if (!hit) break;
    ShadingPoint p = make_shading_point(frame, frame.surface(hit->triangle, hit->b1, hit->b2), -ray.direction);
    // Emission reached by BSDF sampling, weighted against light sampling (MIS).
    glm::vec3 le = emitted_radiance(frame, p);
    if (le != glm::vec3(0.0f)) {
      float weight = 1.0f;
      if (depth > 0) {
        float cos_e = std::abs(glm::dot(p.surface.geometric_normal, ray.direction));
        float pdf_light = emitter_pdf_area(frame, p.surface.triangle) * hit->t * hit->t / std::max(cos_e, 1e-12f);
        weight = power_heuristic(previous_bsdf_pdf, pdf_light);
      }
      add(depth, throughput * le * weight);
    }
    if (depth >= max_reflections) break;
    if (edit && depth == 0) receiver = edit->receiver(p.surface);
    if (edit && depth == 1 && edit->transfers(receiver)) {
      // y: what leaves it (its emission, above, is direct light at x) goes through the edit.
      std::uint32_t j = edit->gather_column(p.surface.position, p.surface.shading_normal);
      transfer = edit->transfer_scale(receiver, j);
      out.edited_indirect += throughput * transfer * edit->gather_offset(j);
    }
    glm::vec3 x = p.surface.position;
    // Next-event estimation: every punctual light, plus one emitter sample with MIS.
    for (const auto& light : frame.lights) {
      PunctualIncidence inc = punctual_incidence(frame, light, x, p.ng);
      if (inc.radiance == glm::vec3(0.0f)) continue;
      glm::vec3 c = p.bsdf.eval(p.n, p.wo, inc.wi) * inc.radiance * std::max(0.0f, glm::dot(p.n, inc.wi));
      add(depth + 1, throughput * c);
    }
    float u_pick = rng.next_float(), u1 = rng.next_float(), u2 = rng.next_float();
    if (!frame.emitters.empty()) {
      EmitterSample s = sample_emitter(frame, u_pick, u1, u2);
      glm::vec3 d = s.position - x;
      float r2 = glm::dot(d, d);
      if (r2 > 0) {
        float r = std::sqrt(r2);
        glm::vec3 wi = d / r;
        float cos_x = glm::dot(p.ng, wi), cos_e = -glm::dot(s.normal, wi);
        bool faces = cos_e > 0 || frame.emitters[s.emitter].double_sided;
        cos_e = std::abs(cos_e);
        if (cos_x > 0 && faces && cos_e > 0 && frame.visible(x, p.ng, s.position, s.normal)) {
          float pdf_light = s.pdf_area * r2 / cos_e;
          float pdf_bsdf = bsdf_pdf(p.bsdf, p.n, p.wo, wi);
          glm::vec3 f = p.bsdf.eval(p.n, p.wo, wi);
          float w = power_heuristic(pdf_light, pdf_bsdf);
          add(depth + 1, throughput * f * s.radiance * (std::max(0.0f, glm::dot(p.n, wi)) * w / pdf_light));
        }
      }
    }
    // Continue the path by sampling the BRDF.
    BsdfSample bs = sample_bsdf(p.bsdf, p.n, p.wo, rng.next_float(), rng.next_float(), rng.next_float());
    if (bs.pdf <= 0.0f || glm::dot(bs.wi, p.ng) <= 0.0f) break;
    throughput *= bs.f * (std::max(0.0f, glm::dot(p.n, bs.wi)) / bs.pdf);
    if (depth + 1 >= roulette_start) {
      // Unbiased Russian roulette: survivors are divided by the survival probability.
      float q = std::min(0.95f, std::max({throughput.x, throughput.y, throughput.z}));
      if (rng.next_float() >= q) break;
      throughput /= q;
    }
    if (!finite3(throughput) || throughput == glm::vec3(0.0f)) break;
    previous_bsdf_pdf = bs.pdf;
    ray.origin = x + p.ng * (1e-5f * frame.scene_scale);
    ray.direction = bs.wi;
  }
  // The exact terms at x, then the view vectors: only where x has indirect light at all.
  if (edit && max_reflections >= 2 && receiver.count > 0)
    out.edited_indirect = edit->view_scale(receiver) * (out.edited_indirect + edit->offset_term(receiver)) +
                          edit->view_offset(receiver);
  return out;
}

}  // namespace

glm::vec2 stratified_pixel_offset(int s, int n, Rng& rng) {
  int side = int(std::ceil(std::sqrt(double(n))));
  int cx = s % side, cy = s / side;
  return {(float(cx) + rng.next_float()) / float(side), (float(cy) + rng.next_float()) / float(side)};
}

void write_first_hit_layers(const SceneFrame& frame, const Camera& camera, int width, int height, std::size_t pix,
                            RenderResult& r) {
  int x = int(pix % std::size_t(width)), y = int(pix / std::size_t(width));
  Ray centre = camera.generate_ray(float(x) + 0.5f, float(y) + 0.5f, width, height);
  auto hit = frame.intersect(centre, 0.0f, kInf);
  if (!hit) return;
  ShadingPoint p = make_shading_point(frame, frame.surface(hit->triangle, hit->b1, hit->b2), -centre.direction);
  r.albedo[pix] = p.bsdf.layer_albedo();
  r.normal[pix] = p.surface.shading_normal;
  r.depth[pix] = hit->t;
}

RenderResult::RenderResult(int w, int h, bool edited) : width(w), height(h) {
  std::size_t n = std::size_t(w) * std::size_t(h);
  beauty.assign(n, glm::vec3(0.0f));
  direct.assign(n, glm::vec3(0.0f));
  indirect.assign(n, glm::vec3(0.0f));
  albedo.assign(n, glm::vec3(0.0f));
  normal.assign(n, glm::vec3(0.0f));
  depth.assign(n, 0.0f);
  if (edited) edit_effect.assign(n, glm::vec3(0.0f));
}

Ray ray_onto_gather_sample(const SceneFrame& frame, const GatherSet& gather, std::size_t j) {
  glm::vec3 n = gather.normal[j];
  Ray ray;
  ray.origin = gather.position[j] + n * (1e-4f * frame.scene_scale);
  ray.direction = -n;
  return ray;
}

std::vector<glm::vec3> gather_path_radiance(const SceneFrame& frame, const GatherSet& gather, const RenderOptions& o,
                                            int paths) {
  // A camera path at max_bounces reaches its second vertex after one reflection: what
  // leaves that vertex has at most max_bounces reflections of its own.
  int max_reflections = o.max_bounces < 0 ? std::numeric_limits<int>::max() : o.max_bounces;
  std::size_t m = gather.size();
  std::vector<glm::vec3> b(m, glm::vec3(0.0f));
  if (max_reflections < 1) return b;
  // Streams of their own, after every pixel's: the frame's paths stay those of the render without an edit.
  std::uint64_t stream0 = std::uint64_t(1) << 40;
  parallel_chunks(m, 64, [&](std::size_t j0, std::size_t j1) {
    for (std::size_t j = j0; j < j1; ++j) {
      Rng rng(o.seed, stream0 + j);
      Ray ray = ray_onto_gather_sample(frame, gather, j);
      glm::vec3 sum(0.0f);
      for (int s = 0; s < paths; ++s) {
        PathRadiance pr = trace_path(frame, ray, rng, max_reflections, o.roulette_start);
        glm::vec3 leaving = pr.direct + pr.indirect;  // its own emission (pr.emitted) excluded
        if (finite3(leaving)) sum += leaving;  // a non-finite path counts as 0, as in render()
      }
      b[j] = sum / float(std::max(paths, 1));
    }
  });
  return b;
}

RenderResult render(const SceneFrame& frame, const Camera& camera, int width, int height, const RenderOptions& o) {
  if (o.integrator == Integrator::FinalGather) {
    if (o.photons) return render_final_gather(frame, camera, width, height, o, *o.photons);
    auto start = std::chrono::steady_clock::now();
    PhotonMap photons(frame, photon_map_options(o));
    double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    RenderResult r = render_final_gather(frame, camera, width, height, o, photons);
    r.fg.photon_seconds = seconds;
    return r;
  }
  bool edited = o.edit && o.integrator == Integrator::Path;
  RenderResult r(width, height, edited);
  std::size_t n = std::size_t(width) * std::size_t(height);
  int max_reflections = o.max_bounces < 0 ? std::numeric_limits<int>::max() : o.max_bounces + 1;
  int spp = std::max(1, o.spp);
  std::atomic<std::uint64_t> nonfinite{0};
  Progress progress(o.integrator == Integrator::Path ? "path tracing" : "direct lighting", std::uint64_t(height));
  parallel_chunks(n, std::size_t(width), [&](std::size_t begin, std::size_t end) {
    for (std::size_t pix = begin; pix < end; ++pix) {
      int x = int(pix % std::size_t(width)), y = int(pix / std::size_t(width));
      Rng rng(o.seed, pix);
      write_first_hit_layers(frame, camera, width, height, pix, r);
      PathRadiance sum;
      std::uint64_t dropped = 0;
      if (o.integrator == Integrator::Direct) {
        // The view sample: the pixel-centre ray.
        Ray centre = camera.generate_ray(float(x) + 0.5f, float(y) + 0.5f, width, height);
        if (auto hit = frame.intersect(centre, 0.0f, kInf)) {
          ShadingPoint p = make_shading_point(frame, frame.surface(hit->triangle, hit->b1, hit->b2), -centre.direction);
          sum.emitted = emitted_radiance(frame, p);
          DirectOptions d;
          d.emitter_samples = spp;
          sum.direct = direct_lighting(frame, p, rng, d);
          if (!finite3(sum.direct)) {
            sum.direct = glm::vec3(0.0f);
            ++dropped;
          }
        }
      } else {
        for (int s = 0; s < spp; ++s) {
          glm::vec2 off = stratified_pixel_offset(s, spp, rng);
          if (o.pixel_centre) off = glm::vec2(0.5f);
          Ray ray = camera.generate_ray(float(x) + off.x, float(y) + off.y, width, height);
          PathRadiance pr = trace_path(frame, ray, rng, max_reflections, o.roulette_start, o.edit);
          if (!finite3(pr.emitted) || !finite3(pr.direct) || !finite3(pr.indirect) || !finite3(pr.edited_indirect)) {
            ++dropped;  // counted and reported by the tool; never written to a pixel
            continue;
          }
          sum.emitted += pr.emitted;
          sum.direct += pr.direct;
          sum.indirect += pr.indirect;
          sum.edited_indirect += pr.edited_indirect;
        }
        float inv = 1.0f / float(spp);
        sum.emitted *= inv;
        sum.direct *= inv;
        sum.indirect *= inv;
        sum.edited_indirect *= inv;
      }
      glm::vec3 indirect = sum.indirect;
      if (edited) {
        indirect = sum.edited_indirect;
        r.edit_effect[pix] = sum.edited_indirect - sum.indirect;
      }
      r.direct[pix] = sum.direct;
      r.indirect[pix] = indirect;
      r.beauty[pix] = sum.emitted + sum.direct + indirect;
      nonfinite += dropped;
    }
    progress.advance(1);
  });
  progress.finish();
  r.nonfinite_samples = nonfinite;
  r.primary_rays = std::uint64_t(n) * std::uint64_t(o.integrator == Integrator::Path ? spp : 1);
  return r;
}

}  // namespace icheat
