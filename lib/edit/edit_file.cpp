// Edit file codec.
#include "edit/edit_file.h"

#include <Imath/half.h>

#include <cmath>
#include <cstdint>
#include <cstring>

#include "core/error.h"
#include "core/parallel.h"
#include "io/container.h"
#include "sampling/view_samples.h"

namespace icheat {

void SparseRgbRows::append_row(const std::vector<std::uint32_t>& idx, const std::vector<float>& rgb, glm::vec3 e) {
  index.owned().insert(index.owned().end(), idx.begin(), idx.end());
  value.owned().insert(value.owned().end(), rgb.begin(), rgb.end());
  offset.owned().push_back(index.size());
  error.owned().insert(error.owned().end(), {e.x, e.y, e.z});
}

namespace {

std::vector<float> flat(const std::vector<glm::vec3>& v) {
  std::vector<float> out(3 * v.size());
  if (!v.empty()) std::memcpy(out.data(), v.data(), out.size() * sizeof(float));
  return out;
}

// The power-of-two scale of a cedit row: the smallest 2^e ≥ its largest |value| (1 for a zero row).
float storage_scale(std::span<const float> rgb) {
  float largest = 0.0f;
  for (float v : rgb) largest = std::max(largest, std::abs(v));
  if (!(largest > 0.0f)) return 1.0f;
  int e;
  float f = std::frexp(largest, &e);  // largest = f·2^e, f in [0.5, 1)
  return std::ldexp(1.0f, f == 0.5f ? e - 1 : e);
}

// Raw edit rows as float, borrowed (they are gigabytes at 640x480 × 65536; `r` outlives the
// write). Cedit rows zstd-compressed (their indices and values are regular: 3.2x smaller at
// paper scale), in the compact storage of round_row_to_storage when `compact`.
void add_rows(ContainerWriter& w, const std::string& prefix, const SparseRgbRows& r, bool cedit, bool compact,
              std::size_t haar_size) {
  if (!cedit) {
    w.add_borrowed(prefix + "_offset", r.offset.span());
    w.add(prefix + "_error", r.error.span(), {r.rows(), 3});
    w.add_borrowed(prefix + "_index", r.index.span());
    w.add_borrowed(prefix + "_value", r.value.span(), {r.index.size(), 3});
    return;
  }
  w.add_compressed(prefix + "_offset", r.offset.span());
  w.add_compressed(prefix + "_error", r.error.span(), {r.rows(), 3});
  if (!compact) {
    w.add_compressed(prefix + "_index", r.index.span());
    w.add_compressed(prefix + "_value", r.value.span(), {r.index.size(), 3});
    return;
  }
  if (haar_size <= kCeditShortIndexLimit)
    w.add_compressed(prefix + "_index", std::vector<std::uint16_t>(r.index.begin(), r.index.end()));
  else
    w.add_compressed(prefix + "_index", r.index.span());
  std::vector<float> scale(r.rows());
  std::vector<std::uint16_t> half(r.value.size());
  for (std::size_t row = 0; row < r.rows(); ++row) {
    std::span<const float> rgb(r.value.data() + 3 * r.offset[row], 3 * (r.offset[row + 1] - r.offset[row]));
    scale[row] = storage_scale(rgb);
    for (std::size_t k = 0; k < rgb.size(); ++k)
      half[3 * r.offset[row] + k] = imath_float_to_half(rgb[k] / scale[row]);
  }
  w.add_compressed(prefix + "_scale", scale);
  w.add_compressed_bytes(prefix + "_value", DType::F16, {r.index.size(), 3},
                         std::as_bytes(std::span<const std::uint16_t>(half)));
}

}  // namespace

std::array<double, 3> round_row_to_storage(std::span<float> rgb) {
  float scale = storage_scale(rgb);
  std::array<double, 3> change{};
  for (std::size_t k = 0; k < rgb.size(); ++k) {
    float stored = imath_half_to_float(imath_float_to_half(rgb[k] / scale)) * scale;
    double d = double(stored) - double(rgb[k]);
    change[k % 3] += d * d;
    rgb[k] = stored;
  }
  return change;
}

namespace {

// Whether every value is finite, as one branch-free pass (it runs over gigabytes).
bool all_finite(const float* v, std::size_t n) {
  std::uint32_t bad = 0;
  for (std::size_t k = 0; k < n; ++k) {
    std::uint32_t bits;
    std::memcpy(&bits, v + k, 4);
    bad |= std::uint32_t((bits & 0x7f800000u) == 0x7f800000u);
  }
  return bad == 0;
}

// Whether the indices strictly ascend and are all below `limit`.
bool ascending_below(const std::uint32_t* index, std::size_t n, std::size_t limit) {
  if (n == 0) return true;
  std::uint32_t bad = std::uint32_t(index[n - 1] >= limit);
  for (std::size_t k = 1; k < n; ++k) bad |= std::uint32_t(index[k] <= index[k - 1]);
  return bad == 0;
}

SparseRgbRows read_rows(const Container& f, const std::string& prefix, std::size_t rows, std::size_t index_limit) {
  SparseRgbRows r;
  auto offset = f.view<std::uint64_t>(prefix + "_offset", 1);
  auto error = f.view<float>(prefix + "_error", 2);
  // Indices as u32, or u16 (cedit with M ≤ 65536); values as f32, or f16 × a per-row scale (cedit). The u32 and
  // f32 sections are borrowed from the mapping; the compact ones are widened.
  if (f.section(prefix + "_index").dtype == DType::U16) {
    auto short_index = f.view<std::uint16_t>(prefix + "_index", 1);
    r.index = std::vector<std::uint32_t>(short_index.begin(), short_index.end());
  } else {
    r.index = SharedArray<std::uint32_t>::borrow(f.view<std::uint32_t>(prefix + "_index", 1), f.storage());
  }
  bool compact = f.section(prefix + "_value").dtype == DType::F16;
  if (!compact) {
    r.value = SharedArray<float>::borrow(f.view<float>(prefix + "_value", 2), f.storage());
  } else {
    const SectionInfo& s = f.section(prefix + "_value");
    if (s.shape.size() != 2) throw InputError(f.path(), "section '" + prefix + "_value' is not 2-dimensional");
    auto bytes = f.bytes(s);
    std::vector<float> value(bytes.size() / 2);
    for (std::size_t k = 0; k < value.size(); ++k) {
      std::uint16_t h;
      std::memcpy(&h, bytes.data() + 2 * k, 2);
      value[k] = imath_half_to_float(h);
    }
    r.value = std::move(value);
  }
  if (offset.size() != rows + 1 || offset[0] != 0 || offset[rows] != r.index.size() ||
      r.value.size() != 3 * r.index.size() || error.size() != 3 * rows)
    throw InputError(f.path(), "sections '" + prefix + "_*' disagree with the " + std::to_string(rows) + " edited rows");
  for (std::size_t k = 0; k < rows; ++k)
    if (offset[k + 1] < offset[k]) throw InputError(f.path(), prefix + "_offset decreases at row " + std::to_string(k));
  if (compact) {
    auto scale = f.view<float>(prefix + "_scale", 1);
    if (scale.size() != rows) throw InputError(f.path(), "section '" + prefix + "_scale' needs one entry per edited row");
    std::vector<float>& value = r.value.owned();
    for (std::size_t k = 0; k < rows; ++k) {
      if (!(std::isfinite(scale[k]) && scale[k] > 0))
        throw InputError(f.path(), prefix + "_scale of row " + std::to_string(k) + " is not a positive finite number");
      for (std::uint64_t e = 3 * offset[k]; e < 3 * offset[k + 1]; ++e) value[e] *= scale[k];
    }
  }
  // Rows checked in parallel (a raw edit is 1 GB at paper scale); the first bad row is the one reported.
  enum Fault : int { kNone, kOrder, kNonFinite };
  struct FirstFault {
    std::size_t row = SIZE_MAX;
    Fault fault = kNone;
  };
  const std::uint32_t* index = r.index.data();
  const float* value = r.value.data();
  FirstFault first = parallel_reduce_ordered(
      rows, 64, FirstFault{},
      [&](std::size_t r0, std::size_t r1) {
        for (std::size_t k = r0; k < r1; ++k) {
          if (!ascending_below(index + offset[k], offset[k + 1] - offset[k], index_limit)) return FirstFault{k, kOrder};
          if (!all_finite(value + 3 * offset[k], 3 * (offset[k + 1] - offset[k]))) return FirstFault{k, kNonFinite};
        }
        return FirstFault{};
      },
      [](const FirstFault& a, const FirstFault& b) { return a.fault != kNone ? a : b; });
  if (first.fault == kNonFinite)
    throw InputError(f.path(), prefix + "_value holds a non-finite value in row " + std::to_string(first.row));
  if (first.fault == kOrder) {
    std::size_t k = first.row;
    for (std::uint64_t e = offset[k]; e < offset[k + 1]; ++e) {
      if (index[e] >= index_limit)
        throw InputError(f.path(), prefix + "_index " + std::to_string(index[e]) + " is out of range");
      if (e > offset[k] && index[e] <= index[e - 1])
        throw InputError(f.path(), prefix + "_index is not ascending in row " + std::to_string(k));
    }
  }
  r.offset = SharedArray<std::uint64_t>::borrow(offset, f.storage());
  r.error = SharedArray<float>::borrow(error, f.storage());
  return r;
}

std::vector<glm::vec3> read_vector(const Container& f, const std::string& name, std::size_t size) {
  if (!f.find(name)) return {};
  auto v = f.view<float>(name, 2);
  if (v.size() != 3 * size) throw InputError(f.path(), "section '" + name + "' needs " + std::to_string(size) + " RGB entries");
  std::vector<glm::vec3> out(size);
  std::memcpy(out.data(), v.data(), v.size() * sizeof(float));
  for (auto& x : out)
    if (!std::isfinite(x.x + x.y + x.z)) throw InputError(f.path(), "section '" + name + "' holds a non-finite value");
  return out;
}

}  // namespace

EditViewSamples edit_view_samples(const ViewSet& views) {
  EditViewSamples out;
  for (const ViewSample& v : views.samples) {
    out.pixel.push_back(v.pixel);
    out.triangle.push_back(v.surface.triangle);
    out.node.push_back(v.surface.node);
    out.bary.push_back(v.bary);
    out.position.push_back(v.surface.position);
    out.normal.push_back(v.surface.shading_normal);
  }
  return out;
}

void write_edit_file(const std::string& path, const EditData& e) {
  nlohmann::json header = e.header;
  header["view_count"] = e.view_count;
  header["gather_count"] = e.gather_count;
  header["haar_size"] = e.haar_size;
  header["edited_rows"] = e.rows.size();
  header["domain"] = e.wavelet ? "haar" : "sample";
  header["width"] = e.width;
  header["height"] = e.height;
  if (e.pixels.size() != e.rows.size()) throw std::logic_error("edit rows and pixels differ in count");
  ContainerWriter w(e.wavelet ? "cedit" : "edit", header);
  w.add("rows", e.rows);
  w.add("pixels", e.pixels);
  if (e.half_storage && !e.wavelet) throw std::logic_error("half storage is for cedit rows");
  add_rows(w, "d", e.d, e.wavelet, e.half_storage, e.haar_size);
  add_rows(w, "o", e.o, e.wavelet, e.half_storage, e.haar_size);
  auto vec = [&](const char* name, const std::vector<glm::vec3>& v) {
    if (!v.empty()) w.add(name, flat(v), {v.size(), 3});
  };
  if (!e.views.empty()) {
    const EditViewSamples& v = e.views;
    if (v.size() != e.view_count || v.triangle.size() != v.size() || v.node.size() != v.size() ||
        v.bary.size() != v.size() || v.position.size() != v.size() || v.normal.size() != v.size())
      throw std::logic_error("edit view samples disagree with the view count");
    auto floats = [](const auto& a) {
      std::vector<float> out(sizeof(a[0]) / sizeof(float) * a.size());
      if (!a.empty()) std::memcpy(out.data(), a.data(), out.size() * sizeof(float));
      return out;
    };
    w.add_compressed("view_pixel", v.pixel);
    w.add_compressed("view_triangle", v.triangle);
    w.add_compressed("view_node", v.node);
    w.add_compressed("view_bary", floats(v.bary), {v.size(), 2});
    w.add_compressed("view_position", floats(v.position), {v.size(), 3});
    w.add_compressed("view_normal", floats(v.normal), {v.size(), 3});
  }
  if (!e.disocclusion.empty()) {
    if (e.disocclusion.size() != e.view_count) throw std::logic_error("edit disocclusion counts disagree with the view count");
    w.add_compressed("view_disocclusion", e.disocclusion);
  }
  vec("view_scale", e.view_scale);
  vec("view_offset", e.view_offset);
  vec("gather_scale", e.gather_scale);
  vec("gather_offset", e.gather_offset);
  w.write(path);
}

EditData read_edit_file(const Container& f, const std::string& expected_kind) {
  if (f.kind() != "edit" && f.kind() != "cedit")
    throw InputError(f.path(), "is of kind '" + f.kind() + "', expected kind 'edit' or 'cedit'");
  if (!expected_kind.empty() && f.kind() != expected_kind)
    throw InputError(f.path(), "is of kind '" + f.kind() + "', expected kind '" + expected_kind + "'");
  EditData e;
  e.header = f.header();
  e.wavelet = f.kind() == "cedit";
  e.view_count = f.header_field("view_count").get<std::size_t>();
  e.gather_count = f.header_field("gather_count").get<std::size_t>();
  e.haar_size = f.header_field("haar_size").get<std::size_t>();
  e.width = f.header_field("width").get<int>();
  e.height = f.header_field("height").get<int>();
  auto rows = f.view<std::uint32_t>("rows", 1);
  e.rows.assign(rows.begin(), rows.end());
  auto pixels = f.view<std::uint32_t>("pixels", 1);
  if (pixels.size() != rows.size()) throw InputError(f.path(), "sections 'rows' and 'pixels' differ in length");
  for (auto p : pixels)
    if (std::uint64_t(p) >= std::uint64_t(e.width) * std::uint64_t(e.height))
      throw InputError(f.path(), "an edited row's pixel lies outside the " + std::to_string(e.width) + "x" + std::to_string(e.height) + " image");
  e.pixels.assign(pixels.begin(), pixels.end());
  for (std::size_t k = 0; k < e.rows.size(); ++k) {
    if (e.rows[k] >= e.view_count) throw InputError(f.path(), "edited row " + std::to_string(e.rows[k]) + " is out of range");
    if (k && e.rows[k] <= e.rows[k - 1]) throw InputError(f.path(), "edited rows are not ascending");
  }
  std::size_t limit = e.wavelet ? e.haar_size : e.gather_count;
  e.d = read_rows(f, "d", e.rows.size(), limit);
  e.o = read_rows(f, "o", e.rows.size(), limit);
  e.half_storage = f.section("d_value").dtype == DType::F16;
  if (e.half_storage != (f.section("o_value").dtype == DType::F16))
    throw InputError(f.path(), "d_value and o_value are stored in different precisions");
  if (e.half_storage && !e.wavelet) throw InputError(f.path(), "a raw edit must store its rows as f32");
  if (f.find("view_position")) {
    std::size_t n = e.view_count;
    auto pixel = f.view<std::uint32_t>("view_pixel", 1);
    auto triangle = f.view<std::uint32_t>("view_triangle", 1);
    auto node = f.view<std::int32_t>("view_node", 1);
    auto bary = f.view<float>("view_bary", 2);
    auto position = f.view<float>("view_position", 2);
    auto normal = f.view<float>("view_normal", 2);
    if (pixel.size() != n || triangle.size() != n || node.size() != n || bary.size() != 2 * n ||
        position.size() != 3 * n || normal.size() != 3 * n)
      throw InputError(f.path(), "view sample sections disagree with the " + std::to_string(n) + " view samples");
    EditViewSamples& v = e.views;
    v.pixel.assign(pixel.begin(), pixel.end());
    v.triangle.assign(triangle.begin(), triangle.end());
    v.node.assign(node.begin(), node.end());
    v.bary.resize(n);
    v.position.resize(n);
    v.normal.resize(n);
    if (n) {
      std::memcpy(v.bary.data(), bary.data(), bary.size() * sizeof(float));
      std::memcpy(v.position.data(), position.data(), position.size() * sizeof(float));
      std::memcpy(v.normal.data(), normal.data(), normal.size() * sizeof(float));
    }
    std::uint64_t pixels = std::uint64_t(e.width) * std::uint64_t(e.height);
    for (std::size_t i = 0; i < n; ++i) {
      if (v.pixel[i] >= pixels || (i && v.pixel[i] <= v.pixel[i - 1]))
        throw InputError(f.path(), "view sample " + std::to_string(i) + " has a pixel out of range or out of order");
      if (!std::isfinite(v.position[i].x + v.position[i].y + v.position[i].z + v.normal[i].x + v.normal[i].y +
                         v.normal[i].z + v.bary[i].x + v.bary[i].y))
        throw InputError(f.path(), "view sample " + std::to_string(i) + " holds a non-finite value");
    }
    for (std::size_t r = 0; r < e.rows.size(); ++r)
      if (v.pixel[e.rows[r]] != e.pixels[r])
        throw InputError(f.path(), "edited row " + std::to_string(e.rows[r]) + " is pixel " + std::to_string(e.pixels[r]) +
                                       ", its view sample pixel " + std::to_string(v.pixel[e.rows[r]]));
  }
  if (f.find("view_disocclusion")) {
    auto d = f.view<std::uint8_t>("view_disocclusion", 1);
    if (d.size() != e.view_count)
      throw InputError(f.path(), "section 'view_disocclusion' needs one entry per view sample (" + std::to_string(e.view_count) + ")");
    e.disocclusion.assign(d.begin(), d.end());
  }
  e.view_scale = read_vector(f, "view_scale", e.view_count);
  e.view_offset = read_vector(f, "view_offset", e.view_count);
  e.gather_scale = read_vector(f, "gather_scale", e.gather_count);
  e.gather_offset = read_vector(f, "gather_offset", e.gather_count);
  return e;
}

}  // namespace icheat
