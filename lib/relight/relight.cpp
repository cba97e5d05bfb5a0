// relight: input checks, light overrides, the matrix update, the gather-to-gather transfer, the per-lighting
// products and the sweep driver.
#include "relight/relight.h"

#include <Imath/half.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <numbers>
#include <stdexcept>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

#include "core/error.h"
#include "core/hash.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "core/rng.h"
#include "io/container.h"
#include "io/image.h"
#include "render/lighting.h"

namespace icheat {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

// A string header field if present (nullopt when absent); InputError when present but not a string.
std::optional<std::string> optional_string(const Container& f, const std::string& key) {
  auto it = f.header().find(key);
  if (it == f.header().end()) return std::nullopt;
  if (!it->is_string()) throw InputError(f.path(), "header field '" + key + "' is not a string");
  return it->get<std::string>();
}

std::string required_string(const Container& f, const std::string& key) {
  const auto& v = f.header_field(key);
  if (!v.is_string()) throw InputError(f.path(), "header field '" + key + "' is not a string");
  return v.get<std::string>();
}

// Row r of a sample-domain ("edit") D or O scattered into three channels of m values (channel c at dense + c·m).
void expand_sample_row(const SparseRgbRows& rows, std::size_t r, std::size_t m, double* dense) {
  std::fill(dense, dense + 3 * m, 0.0);
  for (std::uint64_t k = rows.offset[r]; k < rows.offset[r + 1]; ++k)
    for (int c = 0; c < 3; ++c) dense[std::size_t(c) * m + rows.index[k]] = rows.value[3 * k + std::size_t(c)];
}

// Culled rows (in row order) into the TransportRows layout the products read.
TransportRows assemble_rows(std::vector<CulledRow>& culled, std::size_t m, std::size_t haar) {
  TransportRows out;
  out.gather_count = m;
  out.haar_size = haar;
  out.row_offset.reserve(culled.size() + 1);
  std::size_t total = 0;
  for (const auto& c : culled) total += c.index.size();
  out.index.reserve(total);
  out.value.reserve(3 * total);
  for (auto& c : culled) {
    out.index.insert(out.index.end(), c.index.begin(), c.index.end());
    out.value.insert(out.value.end(), c.value.begin(), c.value.end());
    out.row_offset.push_back(out.index.size());
    for (int ch = 0; ch < 3; ++ch) {
      out.row_error.push_back(float(c.relative_error[std::size_t(ch)]));
      out.row_energy.push_back(float(c.total_energy[std::size_t(ch)]));
    }
    c = CulledRow{};  // release as we go: E and F may be large
  }
  return out;
}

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

bool parse_floats(const std::string& text, std::size_t count, glm::vec3& out) {
  std::size_t start = 0;
  for (std::size_t k = 0; k < count; ++k) {
    std::size_t end = text.find(',', start);
    if ((end == std::string::npos) != (k + 1 == count)) return false;
    std::string item = text.substr(start, end == std::string::npos ? std::string::npos : end - start);
    if (item.empty()) return false;
    char* stop = nullptr;
    float v = std::strtof(item.c_str(), &stop);
    if (stop != item.c_str() + item.size() || !std::isfinite(v)) return false;
    out[int(k)] = v;
    start = end + 1;
  }
  return true;
}

}  // namespace

// ------------------------------------------------------------------ inputs

RelightInputs load_relight_inputs(const std::string& scene_path, const std::string& gather_path,
                                  const std::string& transport_path, const std::string& edit_path) {
  RelightInputs in;
  in.scene_path = scene_path;
  in.gather_path = gather_path;
  in.transport_path = transport_path;
  in.edit_path = edit_path;
  // Kinds first: a .gather passed as the transport is "the wrong kind", not "another gather set".
  Container gather_file = Container::open(gather_path, "gather");
  Container transport_file = Container::open(transport_path, "transport");
  std::optional<Container> edit_file;
  if (!edit_path.empty()) {
    std::error_code ec;
    if (!std::filesystem::exists(edit_path, ec)) throw InputError(edit_path, "no such file");
    edit_file.emplace(Container::open(edit_path));
    if (edit_file->kind() != "edit" && edit_file->kind() != "cedit")
      throw InputError(edit_path, "is of kind '" + edit_file->kind() + "', expected kind 'edit' or 'cedit'");
  }
  in.asset = SceneAsset::load(scene_path);
  in.scene_hash = hex64(in.asset.content_hash);
  in.gather_hash = content_hash_hex(gather_file);
  in.transport_hash = content_hash_hex(transport_file);

  std::string gather_scene = required_string(gather_file, "scene_hash");
  if (gather_scene != in.scene_hash)
    throw InputError(gather_path, "was made from another scene (scene hash " + gather_scene + ", " + scene_path +
                                      " has " + in.scene_hash + ")");
  if (auto s = optional_string(transport_file, "scene_hash"); s && *s != in.scene_hash)
    throw InputError(transport_path, "was made from another scene (scene hash " + *s + ", " + scene_path + " has " +
                                         in.scene_hash + ")");
  check_made_from(transport_file, "gather", gather_file, "was made with another gather set", true);

  in.gather = read_gather_set(gather_file);
  in.transport = read_transport_file(transport_file);
  const TransportRows& rows = in.transport.rows;
  std::size_t n = in.transport.views.samples.size();
  if (rows.row_begin != 0 || rows.rows() != n)
    throw InputError(transport_path, "holds rows " + std::to_string(rows.row_begin) + ":" +
                                         std::to_string(rows.row_begin + rows.rows()) + " of " + std::to_string(n) +
                                         " only (a shard); merge the shards first");
  if (rows.gather_count != in.gather.size() || rows.haar_size != haar_size(in.gather.size()))
    throw InputError(transport_path, "has " + std::to_string(rows.gather_count) + " gather columns, " + gather_path +
                                         " has " + std::to_string(in.gather.size()) + " samples");
  const auto& frame = transport_file.header_field("frame");
  const auto& fps = transport_file.header_field("fps");
  if (!frame.is_number_integer() || !fps.is_number() || !(fps.get<double>() > 0))
    throw InputError(transport_path, "header 'frame' / 'fps' are not an integer frame and a positive rate");
  in.frame = frame.get<int>();
  in.time = double(in.frame) / fps.get<double>();

  if (edit_file) {
    const Container& f = *edit_file;
    check_made_from(f, "transport", transport_file, "was made for another transport", false);
    check_made_from(f, "gather", gather_file, "was made for another gather set", false);
    if (auto s = optional_string(f, "scene_hash"); s && *s != in.scene_hash)
      throw InputError(edit_path, "was made from another scene (scene hash " + *s + ", " + scene_path + " has " +
                                      in.scene_hash + ")");
    EditData e = read_edit_file(f);
    if (e.view_count != n)
      throw InputError(edit_path, "was made for " + std::to_string(e.view_count) + " view samples, " + transport_path +
                                      " has " + std::to_string(n));
    if (e.gather_count != rows.gather_count || e.haar_size != rows.haar_size)
      throw InputError(edit_path, "was made for " + std::to_string(e.gather_count) + " gather samples (basis " +
                                      std::to_string(e.haar_size) + "), " + transport_path + " has " +
                                      std::to_string(rows.gather_count) + " (basis " + std::to_string(rows.haar_size) +
                                      ")");
    const ViewSet& views = in.transport.views;
    if (e.width != views.width || e.height != views.height)
      throw InputError(edit_path, "was made for a " + std::to_string(e.width) + "x" + std::to_string(e.height) +
                                      " image, " + transport_path + " is " + std::to_string(views.width) + "x" +
                                      std::to_string(views.height));
    for (std::size_t r = 0; r < e.rows.size(); ++r)
      if (r < e.pixels.size() && e.pixels[r] != views.samples[e.rows[r]].pixel)
        throw InputError(edit_path, "edited row " + std::to_string(e.rows[r]) + " is pixel " +
                                        std::to_string(e.pixels[r]) + ", in " + transport_path + " it is pixel " +
                                        std::to_string(views.samples[e.rows[r]].pixel) + " (another view set)");
    in.edit = std::move(e);
    in.edit_hash = content_hash_hex(f);
  }
  return in;
}

// ------------------------------------------------------------------ light overrides

LightOverride parse_light_override(const std::string& text) {
  LightOverride o;
  o.text = text;
  auto bad = [&](const std::string& why) {
    return UsageError("--light '" + text + "' " + why +
                      " (expected NAME:intensity=X, NAME:color=R,G,B, NAME:position=X,Y,Z or NAME:direction=X,Y,Z)");
  };
  std::size_t eq = text.find('=');
  if (eq == std::string::npos) throw bad("has no '='");
  std::size_t colon = text.rfind(':', eq);
  if (colon == std::string::npos || colon == 0) throw bad("does not start with a light name and ':'");
  o.light = text.substr(0, colon);
  std::string field = text.substr(colon + 1, eq - colon - 1), value = text.substr(eq + 1);
  if (field == "intensity") {
    o.field = LightOverride::Field::Intensity;
    if (!parse_floats(value, 1, o.value) || o.value.x < 0) throw bad("needs one non-negative number");
  } else if (field == "color" || field == "colour") {
    o.field = LightOverride::Field::Color;
    if (!parse_floats(value, 3, o.value) || glm::any(glm::lessThan(o.value, glm::vec3(0.0f))))
      throw bad("needs three non-negative numbers R,G,B");
  } else if (field == "position") {
    o.field = LightOverride::Field::Position;
    if (!parse_floats(value, 3, o.value)) throw bad("needs three numbers X,Y,Z");
  } else if (field == "direction") {
    o.field = LightOverride::Field::Direction;
    if (!parse_floats(value, 3, o.value) || !(glm::length(o.value) > 0)) throw bad("needs a non-zero vector X,Y,Z");
    o.value = glm::normalize(o.value);
  } else {
    throw bad("names no known property '" + field + "'");
  }
  return o;
}

std::size_t find_light(const std::vector<PunctualLight>& lights, const std::string& name, const std::string& scene) {
  for (std::size_t k = 0; k < lights.size(); ++k)
    if (lights[k].name == name) return k;
  std::string known;
  for (const auto& l : lights) known += (known.empty() ? "" : ", ") + l.name;
  throw InputError(scene, "has no punctual light '" + name + "' (" +
                              (known.empty() ? std::string("it has no punctual lights") : "its lights: " + known) + ")");
}

void apply_light_overrides(std::vector<PunctualLight>& lights, const std::vector<LightOverride>& overrides,
                           const std::string& scene) {
  for (const auto& o : overrides) {
    PunctualLight& l = lights[find_light(lights, o.light, scene)];
    switch (o.field) {
      case LightOverride::Field::Intensity: l.intensity = o.value.x; break;
      case LightOverride::Field::Color: l.color = o.value; break;
      case LightOverride::Field::Position:
        if (l.type == LightType::Directional)
          throw InputError(scene, "light '" + l.name + "' is directional: it has a direction, no position");
        l.position = o.value;
        break;
      case LightOverride::Field::Direction:
        if (l.type == LightType::Point)
          throw InputError(scene, "light '" + l.name + "' is a point light: it has a position, no direction");
        l.direction = o.value;
        break;
    }
  }
}

// ------------------------------------------------------------------ precomputed operators

SparseHaarSynthesizer::SparseHaarSynthesizer(std::size_t m) : m_(m), size_(haar_size(m)), diff_(9 * m, 0.0) {
  levels_ = 0;
  while ((std::size_t(1) << levels_) < size_) ++levels_;
  inv_sqrt_width_.resize(std::size_t(levels_) + 1);
  for (int l = 0; l <= levels_; ++l) inv_sqrt_width_[std::size_t(l)] = 1.0 / std::sqrt(double(size_ >> l));
}

void SparseHaarSynthesizer::scatter(Row r, std::size_t stride, std::size_t slot, double* constant) {
  double* d = diff_.data() + slot;
  for (int c = 0; c < 3; ++c) constant[c] = 0.0;
  for (std::size_t e = 0; e < r.count; ++e) {
    std::uint32_t k = r.index[e];
    const float* v = r.value + 3 * e;
    if (k == 0) {  // the scaling function: 1/√M on every column
      for (int c = 0; c < 3; ++c) constant[c] += double(v[c]) * inv_sqrt_width_[0];
      continue;
    }
    if (k >= size_) throw std::invalid_argument("SparseHaarSynthesizer: coefficient index beyond haar_size(m)");
    int level = 31 - __builtin_clz(k);
    std::size_t width = size_ >> level, begin = (std::size_t(k) - (std::size_t(1) << level)) * width;
    std::size_t middle = begin + width / 2, end = begin + width;
    if (begin >= m_) continue;  // the support lies in the zero padding
    double w = inv_sqrt_width_[std::size_t(level)];
    for (int c = 0; c < 3; ++c) {
      double step = double(v[c]) * w;
      d[stride * begin + std::size_t(c)] += step;
      if (middle < m_) d[stride * middle + std::size_t(c)] -= 2.0 * step;
      if (end < m_) d[stride * end + std::size_t(c)] += step;
    }
  }
}

void SparseHaarSynthesizer::synthesize(const std::uint32_t* index, const float* value, std::size_t count,
                                       double* out) {
  double acc[3];
  scatter({index, value, count}, 3, 0, acc);
  double a0 = acc[0], a1 = acc[1], a2 = acc[2];  // in registers (see synthesize_update)
  double* d = diff_.data();
  double* out0 = out;
  double* out1 = out + m_;
  double* out2 = out + 2 * m_;
  for (std::size_t j = 0; j < m_; ++j) {
    a0 += d[3 * j];
    a1 += d[3 * j + 1];
    a2 += d[3 * j + 2];
    d[3 * j] = d[3 * j + 1] = d[3 * j + 2] = 0.0;  // zero for the next call, while the line is in cache
    out0[j] = a0;
    out1[j] = a1;
    out2[j] = a2;
  }
}

void SparseHaarSynthesizer::synthesize_update(Row t, Row d, Row o, double* out) {
  double acc[9];
  scatter(t, 9, 0, acc);
  scatter(d, 9, 3, acc + 3);
  scatter(o, 9, 6, acc + 6);
  // Locals, not acc[]: the array's address escaped into scatter(), which would keep the sums in memory.
  double t0 = acc[0], t1 = acc[1], t2 = acc[2], d0 = acc[3], d1 = acc[4], d2 = acc[5], o0 = acc[6], o1 = acc[7],
         o2 = acc[8];
  double* diff = diff_.data();
  double* out0 = out;
  double* out1 = out + m_;
  double* out2 = out + 2 * m_;
  for (std::size_t j = 0; j < m_; ++j) {
    double* s = diff + 9 * j;
    t0 += s[0];
    t1 += s[1];
    t2 += s[2];
    d0 += s[3];
    d1 += s[4];
    d2 += s[5];
    o0 += s[6];
    o1 += s[7];
    o2 += s[8];
    for (int q = 0; q < 9; ++q) s[q] = 0.0;
    out0[j] = d0 * t0 + o0;
    out1[j] = d1 * t1 + o1;
    out2[j] = d2 * t2 + o2;
  }
}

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
  out.e = assemble_rows(culled, m, t.haar_size);
  out.seconds = seconds_since(start);
  return out;
}

TransportRows compute_gather_transfer(const SceneFrame& frame, const GatherSet& g, std::size_t keep) {
  std::size_t m = g.size();
  std::size_t tiles = (m + 15) / 16;
  std::vector<CulledRow> culled(m);
  CullOptions cull;
  cull.keep = keep;
  Progress progress("gather-to-gather transfer", m);
  // Receivers in tiles of 16 consecutive gather samples: neighbours in the cluster order, so the 16 rays to one
  // sender are coherent (DESIGN §9).
  struct Worker {  // per thread, not per tile: gather_transfer_rows writes every entry
    RowCompressor compressor;
    std::vector<double> dense;
  };
  PerThread<Worker> workers([&] { return Worker{RowCompressor(m, 3), std::vector<double>(16 * 3 * m)}; });
  parallel_chunks(tiles, 1, [&](std::size_t t0, std::size_t t1) {
    RowCompressor& compressor = workers.local().compressor;
    std::vector<double>& dense = workers.local().dense;
    for (std::size_t t = t0; t < t1; ++t) {
      std::size_t first = 16 * t;
      int count = int(std::min<std::size_t>(16, m - first));
      gather_transfer_rows(frame, g, first, count, dense.data());
      for (int a = 0; a < count; ++a) {
        double* row = dense.data() + std::size_t(a) * 3 * m;
        const double* channels[3] = {row, row + m, row + 2 * m};
        compressor.compress(channels, cull, culled[first + std::size_t(a)]);
      }
      progress.advance(std::uint64_t(count));
    }
  });
  progress.finish();
  return assemble_rows(culled, m, haar_size(m));
}

// ------------------------------------------------------------------ the sparse product

std::vector<PackedCoefficient> pack_coefficients(std::span<const glm::dvec3> coefficients) {
  std::vector<PackedCoefficient> out(coefficients.size());
  for (std::size_t k = 0; k < coefficients.size(); ++k)
    out[k] = {{float(coefficients[k].x), float(coefficients[k].y), float(coefficients[k].z)}, 0.0f};
  return out;
}

std::vector<glm::vec3> sparse_product(const TransportRows& rows, std::span<const PackedCoefficient> w) {
  std::vector<glm::vec3> out(rows.rows());
  // Indices below haar_size are the rows' invariant (read_transport_file and RowCompressor check it), so the hot
  // loop does not re-read the index array to check them.
  if (rows.index.size() * 3 != rows.value.size() || w.size() < rows.haar_size)
    throw std::invalid_argument("sparse_product: rows and vector disagree");
  const std::uint32_t* index = rows.index.data();
  const float* value = rows.value.data();
  const std::uint64_t total = rows.index.size();
  parallel_chunks(rows.rows(), 512, [&](std::size_t r0, std::size_t r1) {
    for (std::size_t r = r0; r < r1; ++r) {
      std::uint64_t k = rows.row_offset[r], end = rows.row_offset[r + 1];
#if defined(__SSE2__)
      // An unaligned 4-float load of a 3-float value reads the next value's red into lane 3, where the pad (0)
      // cancels it; the file's last value has no successor and takes the scalar path below.
      std::uint64_t vector_end = end == total ? (end > k ? end - 1 : k) : end;
      __m128 a0 = _mm_setzero_ps(), a1 = _mm_setzero_ps(), a2 = _mm_setzero_ps(), a3 = _mm_setzero_ps();
      for (; k + 4 <= vector_end; k += 4) {
        a0 = _mm_add_ps(a0, _mm_mul_ps(_mm_loadu_ps(value + 3 * k), _mm_load_ps(w[index[k]].rgb)));
        a1 = _mm_add_ps(a1, _mm_mul_ps(_mm_loadu_ps(value + 3 * k + 3), _mm_load_ps(w[index[k + 1]].rgb)));
        a2 = _mm_add_ps(a2, _mm_mul_ps(_mm_loadu_ps(value + 3 * k + 6), _mm_load_ps(w[index[k + 2]].rgb)));
        a3 = _mm_add_ps(a3, _mm_mul_ps(_mm_loadu_ps(value + 3 * k + 9), _mm_load_ps(w[index[k + 3]].rgb)));
      }
      for (; k < vector_end; ++k)
        a0 = _mm_add_ps(a0, _mm_mul_ps(_mm_loadu_ps(value + 3 * k), _mm_load_ps(w[index[k]].rgb)));
      alignas(16) float sum[4];
      _mm_store_ps(sum, _mm_add_ps(_mm_add_ps(a0, a1), _mm_add_ps(a2, a3)));
      glm::vec3 acc(sum[0], sum[1], sum[2]);
#else
      glm::vec3 acc(0.0f);
#endif
      for (; k < end; ++k) {
        const float* c = w[index[k]].rgb;
        acc += glm::vec3(value[3 * k] * c[0], value[3 * k + 1] * c[1], value[3 * k + 2] * c[2]);
      }
      out[r] = acc;
    }
  });
  return out;
}

namespace {

// IEEE binary16 from binary32, rounded to nearest even (subnormals kept, overflow to infinity).
// Imath's conversions (round to nearest even), as the cedit storage and inspect use.
std::uint16_t float_to_half(float f) { return imath_float_to_half(f); }
float half_to_float(std::uint16_t h) { return imath_half_to_float(h); }

#if defined(__x86_64__) || defined(__i386__)
// One 8-byte load and one conversion per coefficient: lanes r, g, b and the index's bits as a half, which the
// vector's zero pad cancels (a NaN there stays in the ignored lane).
__attribute__((target("sse2,f16c"), always_inline)) inline __m128 compact_term(const CompactCoefficient* coef,
                                                                                const PackedCoefficient* w) {
  __m128 v = _mm_cvtph_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(coef)));
  return _mm_mul_ps(v, _mm_load_ps(w[coef->index].rgb));
}

// Eight running sums per row, a_j over the coefficients k ≡ j (mod 8) in order, the tail into a_0, combined as
// ((a0+a4) + (a1+a5)) + ((a2+a6) + (a3+a7)): eight independent addition chains, so the latency of one add does not
// bound the loop. compact_product_avx512 keeps the same sums in two 512-bit registers (128-bit lane j of the first
// is a_j, of the second a_{j+4}), so both give the same bytes.
__attribute__((target("sse2,f16c"))) inline glm::vec3 combine_sums(const __m128* a, float scale) {
  __m128 t0 = _mm_add_ps(a[0], a[4]), t1 = _mm_add_ps(a[1], a[5]), t2 = _mm_add_ps(a[2], a[6]),
         t3 = _mm_add_ps(a[3], a[7]);
  alignas(16) float sum[4];
  _mm_store_ps(sum, _mm_add_ps(_mm_add_ps(t0, t1), _mm_add_ps(t2, t3)));
  return glm::vec3(sum[0], sum[1], sum[2]) * scale;
}

__attribute__((target("sse2,f16c"))) void compact_product_f16c(const CompactRows& rows, const PackedCoefficient* w,
                                                                std::size_t r0, std::size_t r1, glm::vec3* out) {
  const CompactCoefficient* coef = rows.coefficients.data();
  for (std::size_t r = r0; r < r1; ++r) {
    std::uint64_t k = rows.row_offset[r], end = rows.row_offset[r + 1];
    __m128 a[8];
    for (auto& x : a) x = _mm_setzero_ps();
    for (; k + 8 <= end; k += 8)
      for (int j = 0; j < 8; ++j) a[j] = _mm_add_ps(a[j], compact_term(coef + k + j, w));
    for (; k < end; ++k) a[0] = _mm_add_ps(a[0], compact_term(coef + k, w));
    out[r] = combine_sums(a, rows.row_scale[r]);
  }
}

// GCC 12's AVX-512 headers start some intrinsics from an "undefined" register and then warn about it.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
__attribute__((target("avx512f,f16c"))) inline __m512 compact_terms4(const CompactCoefficient* coef,
                                                                      const PackedCoefficient* w) {
  __m512 v = _mm512_cvtph_ps(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(coef)));
  __m512 b = _mm512_castps128_ps512(_mm_load_ps(w[coef[0].index].rgb));
  b = _mm512_insertf32x4(b, _mm_load_ps(w[coef[1].index].rgb), 1);
  b = _mm512_insertf32x4(b, _mm_load_ps(w[coef[2].index].rgb), 2);
  b = _mm512_insertf32x4(b, _mm_load_ps(w[coef[3].index].rgb), 3);
  return _mm512_mul_ps(v, b);
}

__attribute__((target("avx512f,f16c"))) void compact_product_avx512(const CompactRows& rows,
                                                                     const PackedCoefficient* w, std::size_t r0,
                                                                     std::size_t r1, glm::vec3* out) {
  const CompactCoefficient* coef = rows.coefficients.data();
  for (std::size_t r = r0; r < r1; ++r) {
    std::uint64_t k = rows.row_offset[r], end = rows.row_offset[r + 1];
    __m512 low = _mm512_setzero_ps(), high = _mm512_setzero_ps();
    for (; k + 8 <= end; k += 8) {
      low = _mm512_add_ps(low, compact_terms4(coef + k, w));
      high = _mm512_add_ps(high, compact_terms4(coef + k + 4, w));
    }
    __m128 a[8] = {_mm512_castps512_ps128(low),      _mm512_extractf32x4_ps(low, 1),
                   _mm512_extractf32x4_ps(low, 2),   _mm512_extractf32x4_ps(low, 3),
                   _mm512_castps512_ps128(high),     _mm512_extractf32x4_ps(high, 1),
                   _mm512_extractf32x4_ps(high, 2),  _mm512_extractf32x4_ps(high, 3)};
    for (; k < end; ++k) a[0] = _mm_add_ps(a[0], compact_term(coef + k, w));
    out[r] = combine_sums(a, rows.row_scale[r]);
  }
}
#pragma GCC diagnostic pop
#endif

void compact_product_scalar(const CompactRows& rows, const PackedCoefficient* w, std::size_t r0, std::size_t r1,
                            glm::vec3* out) {
  for (std::size_t r = r0; r < r1; ++r) {
    glm::vec3 acc(0.0f);
    for (std::uint64_t k = rows.row_offset[r]; k < rows.row_offset[r + 1]; ++k) {
      const CompactCoefficient& c = rows.coefficients[k];
      const float* b = w[c.index].rgb;
      acc += glm::vec3(half_to_float(c.rgb[0]) * b[0], half_to_float(c.rgb[1]) * b[1], half_to_float(c.rgb[2]) * b[2]);
    }
    out[r] = acc * rows.row_scale[r];
  }
}

bool has_avx512() {
#if defined(__x86_64__) || defined(__i386__)
  static const bool yes = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("f16c");
  return yes;
#else
  return false;
#endif
}

bool has_f16c() {
#if defined(__x86_64__) || defined(__i386__)
  static const bool yes = __builtin_cpu_supports("f16c");
  return yes;
#else
  return false;
#endif
}

}  // namespace

CompactRows compact_rows(const TransportRows& rows) {
  if (rows.haar_size > kCompactMaxHaarSize)
    throw std::invalid_argument("compact_rows: a basis of " + std::to_string(rows.haar_size) +
                                " does not fit 16-bit indices");
  CompactRows out;
  out.haar_size = rows.haar_size;
  out.row_offset = rows.row_offset;
  out.coefficients.resize(rows.index.size());
  out.row_scale.resize(rows.rows());
  out.row_error.resize(3 * rows.rows());
  parallel_chunks(rows.rows(), 1024, [&](std::size_t r0, std::size_t r1) {
    for (std::size_t r = r0; r < r1; ++r) {
      std::uint64_t first = rows.row_offset[r], end = rows.row_offset[r + 1];
      float largest = 0.0f;
      for (std::uint64_t k = 3 * first; k < 3 * end; ++k) largest = std::max(largest, std::abs(rows.value[k]));
      float scale = largest > 0 ? largest : 1.0f, inverse = 1.0f / scale;
      double error[3] = {0, 0, 0}, energy[3] = {0, 0, 0};
      for (std::uint64_t k = first; k < end; ++k) {
        CompactCoefficient& c = out.coefficients[k];
        c.index = std::uint16_t(rows.index[k]);
        for (int ch = 0; ch < 3; ++ch) {
          float v = rows.value[3 * k + std::size_t(ch)];
          c.rgb[ch] = float_to_half(v * inverse);
          double back = double(half_to_float(c.rgb[ch])) * double(scale);
          error[ch] += (back - v) * (back - v);
          energy[ch] += double(v) * double(v);
        }
      }
      out.row_scale[r] = scale;
      for (int ch = 0; ch < 3; ++ch)
        out.row_error[3 * r + std::size_t(ch)] = energy[ch] > 0 ? float(std::sqrt(error[ch] / energy[ch])) : 0.0f;
    }
  });
  return out;
}

std::vector<glm::vec3> sparse_product(const CompactRows& rows, std::span<const PackedCoefficient> w) {
  std::vector<glm::vec3> out(rows.rows());
  if (w.size() < rows.haar_size) throw std::invalid_argument("sparse_product: rows and vector disagree");
  bool f16c = has_f16c(), avx512 = has_avx512();
  parallel_chunks(rows.rows(), 512, [&](std::size_t r0, std::size_t r1) {
#if defined(__x86_64__) || defined(__i386__)
    if (avx512) {
      compact_product_avx512(rows, w.data(), r0, r1, out.data());
      return;
    }
    if (f16c) {
      compact_product_f16c(rows, w.data(), r0, r1, out.data());
      return;
    }
#endif
    compact_product_scalar(rows, w.data(), r0, r1, out.data());
  });
  return out;
}

// ------------------------------------------------------------------ the engine

Relighter::Relighter(SceneFrame& frame, const GatherSet& gather, const ViewSet& views, const TransportRows& rows,
                     const EditData* edit, const RelightOptions& options)
    : frame_(frame), gather_(gather), views_(views), rows_(rows), edit_(edit), options_(options) {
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
  if (edit && !edit->rows.empty()) edit_update_ = compute_edit_update(rows, *edit, options.edit_keep);
  if (options.bounces > 0) {
    auto start = Clock::now();
    transfer_ = compute_gather_transfer(frame, gather, options.bounce_keep);
    transfer_seconds_ = seconds_since(start);
  }
  // Compact rows are made from the exact ones (the matrix update reads float T), once.
  if (options.compact && rows.haar_size <= kCompactMaxHaarSize) {
    compact_t_ = compact_rows(rows);
    if (edit_update_) compact_e_ = compact_rows(edit_update_->e);
    if (transfer_) compact_f_ = compact_rows(*transfer_);
  }
}

Relighter::Direct Relighter::direct_from(const std::vector<PunctualLight>& lights, bool emitters,
                                         RelightTimings& timings) {
  LightsSwap swap(frame_, lights);
  Direct d;
  auto start = Clock::now();
  std::size_t n = views_.samples.size();
  d.view.resize(n);
  DirectOptions o;
  o.emitter_samples = options_.view_samples;
  o.include_emitters = emitters;
  parallel_chunks(n, 256, [&](std::size_t i0, std::size_t i1) {
    for (std::size_t i = i0; i < i1; ++i) {
      // Keyed by pixel, so a view sample draws the same numbers whatever else the view set holds.
      Rng rng(options_.seed ^ 0x76696577646972ull, views_.samples[i].pixel);
      d.view[i] = direct_lighting(frame_, points_[i], rng, o);
    }
  });
  auto gathered = Clock::now();
  timings.direct += std::chrono::duration<double>(gathered - start).count();
  // With no area-light samples gather_direct_radiance sums the punctual lights alone.
  d.gather = gather_direct_radiance(frame_, gather_, emitters ? options_.gather_samples : 0, options_.seed);
  timings.gather += seconds_since(gathered);
  return d;
}

RelightImage Relighter::shade(const Direct& direct, RelightTimings timings) {
  auto product = [](const TransportRows& rows, const std::optional<CompactRows>& compact,
                    const std::vector<PackedCoefficient>& w) {
    return compact ? sparse_product(*compact, w) : sparse_product(rows, w);
  };
  RelightImage img;
  img.coefficient_bytes = coefficient_bytes();
  img.emitted = emitted_;
  img.direct = direct.view;
  std::size_t M = rows_.haar_size, m = gather_.size();
  // Multi-bounce at the gather samples: B_{k+1} = B_d + F·B_k (HPB06's v = v_d + F·(I + M)·g_d, iterated).
  std::vector<glm::vec3> b = direct.gather;
  if (transfer_) {
    auto start = Clock::now();
    for (int k = 0; k < options_.bounces; ++k) {
      auto w = pack_coefficients(gather_vector_coefficients(b, M));
      auto fb = product(*transfer_, compact_f_, w);
      for (std::size_t j = 0; j < m; ++j) b[j] = direct.gather[j] + fb[j];
      img.coefficients_read += transfer_->index.size();
    }
    timings.bounces += seconds_since(start);
  }
  img.gather_radiance = b;

  // B' = s^g∘B + o^g: the last bounce's source, the one the artist controls.
  auto start = Clock::now();
  bool gather_vectors = edit_ && (!edit_->gather_scale.empty() || !edit_->gather_offset.empty());
  auto wb = pack_coefficients(gather_vector_coefficients(b, M));
  std::vector<PackedCoefficient> wb_edited;
  if (gather_vectors) {
    std::vector<glm::vec3> edited = b;
    for (std::size_t j = 0; j < m; ++j) {
      if (!edit_->gather_scale.empty()) edited[j] *= edit_->gather_scale[j];
      if (!edit_->gather_offset.empty()) edited[j] += edit_->gather_offset[j];
    }
    wb_edited = pack_coefficients(gather_vector_coefficients(edited, M));
  }
  const std::vector<PackedCoefficient>& wb_prime = gather_vectors ? wb_edited : wb;
  auto transformed = Clock::now();
  timings.transform += std::chrono::duration<double>(transformed - start).count();

  img.indirect = product(rows_, compact_t_, wb);
  img.coefficients_read += rows_.index.size();
  if (gather_vectors) {
    img.edited_indirect = product(rows_, compact_t_, wb_prime);
    img.coefficients_read += rows_.index.size();
  } else {
    img.edited_indirect = img.indirect;
  }
  auto multiplied = Clock::now();
  timings.product += std::chrono::duration<double>(multiplied - transformed).count();

  if (edit_) {
    if (edit_update_) {
      auto e = product(edit_update_->e, compact_e_, wb_prime);
      img.coefficients_read += edit_update_->e.index.size();
      for (std::size_t r = 0; r < e.size(); ++r) img.edited_indirect[edit_update_->view_rows[r]] += e[r];
    }
    if (!edit_->view_scale.empty())
      for (std::size_t i = 0; i < img.edited_indirect.size(); ++i) img.edited_indirect[i] *= edit_->view_scale[i];
    if (!edit_->view_offset.empty())
      for (std::size_t i = 0; i < img.edited_indirect.size(); ++i) img.edited_indirect[i] += edit_->view_offset[i];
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

// ------------------------------------------------------------------ sweeps

PunctualLight swept_light(const PunctualLight& base, glm::vec3 centre, SweepMode mode, int f, int frames) {
  PunctualLight l = base;
  if (mode == SweepMode::Scale) {
    double t = frames > 1 ? double(f) / double(frames - 1) : 0.0;
    l.intensity = float(double(base.intensity) * (0.1 + 1.9 * t));
    return l;
  }
  double angle = 2.0 * std::numbers::pi * double(f) / double(std::max(frames, 1));
  float c = float(std::cos(angle)), s = float(std::sin(angle));
  auto rotate = [&](glm::vec3 v) { return glm::vec3(c * v.x + s * v.z, v.y, -s * v.x + c * v.z); };
  l.position = centre + rotate(base.position - centre);
  l.direction = rotate(base.direction);
  return l;
}

SweepStats run_sweep(Relighter& relighter, std::size_t light, SweepMode mode, int frames,
                     const std::function<void(int, const RelightImage&)>& on_frame) {
  SceneFrame& frame = relighter.frame();
  if (light >= frame.lights.size()) throw std::invalid_argument("run_sweep: no such light");
  PunctualLight base = frame.lights[light];
  glm::vec3 centre = 0.5f * (frame.bounds_min + frame.bounds_max);
  relighter.hold_all_lights_but(light);
  SweepStats stats;
  stats.frames = frames;
  for (int f = 0; f < frames; ++f) {
    frame.lights[light] = swept_light(base, centre, mode, f, frames);
    auto start = Clock::now();
    RelightImage img = relighter.relight_swept();
    stats.seconds += seconds_since(start);
    stats.product_seconds += img.product_seconds();
    stats.coefficients_read += img.coefficients_read;
    stats.bytes_read += img.bytes_read();
    if (on_frame) on_frame(f, img);
  }
  frame.lights[light] = base;
  return stats;
}

// ------------------------------------------------------------------ outputs

void write_relight_exr(const std::string& path, const ViewSet& views, const RelightImage& img,
                       const nlohmann::json& metadata) {
  std::vector<std::string> names = {"R", "G", "B"};
  for (const char* layer : {"direct", "indirect", "edited_indirect"})
    for (const char* c : {"R", "G", "B"}) names.push_back(std::string(layer) + "." + c);
  std::size_t pixels = std::size_t(views.width) * std::size_t(views.height), k = names.size();
  std::vector<float> data(pixels * k, 0.0f);
  for (std::size_t i = 0; i < views.samples.size(); ++i) {
    float* p = &data[std::size_t(views.samples[i].pixel) * k];
    glm::vec3 layers[4] = {img.emitted[i] + img.direct[i] + img.edited_indirect[i], img.direct[i], img.indirect[i],
                           img.edited_indirect[i]};
    for (int l = 0; l < 4; ++l)
      for (int c = 0; c < 3; ++c) p[3 * l + c] = layers[l][c];
  }
  write_exr(path, views.width, views.height, names, data, metadata);
}

void write_relight_png(const std::string& path, const ViewSet& views, const RelightImage& img, float exposure_stops) {
  std::vector<float> rgb(std::size_t(views.width) * std::size_t(views.height) * 3, 0.0f);
  for (std::size_t i = 0; i < views.samples.size(); ++i) {
    glm::vec3 beauty = img.emitted[i] + img.direct[i] + img.edited_indirect[i];
    for (int c = 0; c < 3; ++c) rgb[3 * std::size_t(views.samples[i].pixel) + std::size_t(c)] = beauty[c];
  }
  write_png(path, views.width, views.height, 3, rgb, exposure_stops);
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
