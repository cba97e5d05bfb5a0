// Per-pixel images and decoded rows of transport and edit files.
#include "inspect/views.h"

#include <cmath>
#include <fstream>

#include "core/atomic_file.h"
#include "core/error.h"
#include "edit/edit_file.h"
#include "io/container.h"
#include "image/image.h"
#include "transport/transport.h"
#include "wavelet/haar.h"

namespace icheat {
namespace {

CulledRow row_of(std::span<const std::uint64_t> offset, std::span<const std::uint32_t> index,
                 std::span<const float> value, std::size_t r) {
  CulledRow row;
  auto a = std::ptrdiff_t(offset[r]), b = std::ptrdiff_t(offset[r + 1]);
  row.index.assign(index.begin() + a, index.begin() + b);
  row.value.assign(value.begin() + 3 * a, value.begin() + 3 * b);
  return row;
}

glm::vec3 rms(std::span<const float> value, std::uint64_t a, std::uint64_t b) {
  glm::dvec3 sum(0.0);
  for (std::uint64_t k = a; k < b; ++k)
    for (int c = 0; c < 3; ++c) sum[c] += double(value[3 * k + std::size_t(c)]) * value[3 * k + std::size_t(c)];
  return glm::vec3(glm::sqrt(sum));
}

void write_rgb(const std::string& path, int w, int h, const std::vector<glm::vec3>& px, const Container& f,
               const std::string& quantity) {
  std::vector<float> flat(px.size() * 3);
  for (std::size_t i = 0; i < px.size(); ++i)
    for (int c = 0; c < 3; ++c) flat[3 * i + std::size_t(c)] = px[i][c];
  write_exr(path, w, h, {"R", "G", "B"}, flat, {{"icheat:source", f.path()}, {"icheat:quantity", quantity}});
}

}  // namespace

void write_quantity_image(const Container& f, const std::string& quantity, const std::string& path) {
  if (f.kind() == "transport") {
    TransportFile t = read_transport_file(f);
    int w = t.views.width, h = t.views.height;
    std::vector<glm::vec3> px(std::size_t(w) * std::size_t(h), glm::vec3(0.0f));
    for (std::size_t r = 0; r < t.rows.rows(); ++r) {
      std::uint32_t pixel = t.views.samples[t.rows.row_begin + r].pixel;
      const float* e = &t.rows.row_error[3 * r];
      const float* en = &t.rows.row_energy[3 * r];
      if (quantity == "row_error") px[pixel] = {e[0], e[1], e[2]};
      else if (quantity == "row_energy") px[pixel] = glm::sqrt(glm::vec3(en[0], en[1], en[2]));
      else if (quantity == "coefficients") px[pixel] = glm::vec3(float(t.rows.row_offset[r + 1] - t.rows.row_offset[r]));
      else if (quantity == "row_source") px[pixel] = glm::vec3(t.rows.row_source.empty() ? 0.0f : float(t.rows.row_source[r]));
      else throw UsageError("--image: a transport file has row_error, row_energy, coefficients and row_source, not '" + quantity + "'");
    }
    return write_rgb(path, w, h, px, f, quantity);
  }
  if (f.kind() == "edit" || f.kind() == "cedit") {
    EditData e = read_edit_file(f);
    std::vector<glm::vec3> px(std::size_t(e.width) * std::size_t(e.height), glm::vec3(0.0f));
    if (quantity == "disocclusion") {
      // interp-keys' count of keys without a counterpart per view sample; 255 where no key had one.
      if (e.disocclusion.empty())
        throw UsageError("--image disocclusion: " + f.path() + " was not made by interp-keys (no view_disocclusion section)");
      for (std::size_t i = 0; i < e.views.size(); ++i) px[e.views.pixel[i]] = glm::vec3(float(e.disocclusion[i]));
      return write_rgb(path, e.width, e.height, px, f, quantity);
    }
    for (std::size_t r = 0; r < e.rows.size(); ++r) {
      glm::vec3& out = px[e.pixels[r]];
      if (quantity == "d_magnitude") out = rms(e.d.value, e.d.offset[r], e.d.offset[r + 1]);
      else if (quantity == "o_magnitude") out = rms(e.o.value, e.o.offset[r], e.o.offset[r + 1]);
      else if (quantity == "coefficients") out = glm::vec3(float(e.d.offset[r + 1] - e.d.offset[r] + e.o.offset[r + 1] - e.o.offset[r]));
      else if (quantity == "row_error" && e.wavelet) out = {e.d.error[3 * r], e.d.error[3 * r + 1], e.d.error[3 * r + 2]};
      else throw UsageError("--image: an " + f.kind() + " file has d_magnitude, o_magnitude, coefficients" +
                            (e.wavelet ? ", row_error" : "") +
                            (e.disocclusion.empty() ? "" : ", disocclusion") + ", not '" + quantity + "'");
    }
    return write_rgb(path, e.width, e.height, px, f, quantity);
  }
  throw UsageError("--image needs a transport, edit or cedit file; " + f.path() + " is of kind '" + f.kind() + "'");
}

void write_decoded_row(const Container& f, std::uint64_t row, const std::string& path) {
  AtomicOutput out(path);
  std::ofstream csv(out.temp_path());
  if (!csv) throw RuntimeError(path, "cannot create output");
  csv.precision(9);
  if (f.kind() == "transport") {
    TransportFile t = read_transport_file(f);
    if (row < t.rows.row_begin || row >= t.rows.row_begin + t.rows.rows())
      throw UsageError("--decode-row " + std::to_string(row) + " is not among the file's rows");
    CulledRow r = row_of(t.rows.row_offset, t.rows.index, t.rows.value, row - t.rows.row_begin);
    std::size_t m = t.rows.gather_count;
    std::vector<double> channel[3];
    for (int c = 0; c < 3; ++c) {
      channel[c].resize(m);
      reconstruct(r, 3, c, m, channel[c]);
    }
    csv << "j,r,g,b\n";
    for (std::size_t j = 0; j < m; ++j) csv << j << ',' << channel[0][j] << ',' << channel[1][j] << ',' << channel[2][j] << '\n';
  } else if (f.kind() == "edit" || f.kind() == "cedit") {
    EditData e = read_edit_file(f);
    if (row >= e.rows.size()) throw UsageError("--decode-row " + std::to_string(row) + ": the file has " + std::to_string(e.rows.size()) + " edited rows");
    std::size_t m = e.gather_count;
    std::vector<glm::dvec3> d(m, glm::dvec3(0.0)), o(m, glm::dvec3(0.0));
    for (int which = 0; which < 2; ++which) {
      const SparseRgbRows& rows = which ? e.o : e.d;
      auto& dst = which ? o : d;
      if (e.wavelet) {
        CulledRow r = row_of(rows.offset, rows.index, rows.value, row);
        std::vector<double> channel(m);
        for (int c = 0; c < 3; ++c) {
          reconstruct(r, 3, c, m, channel);
          for (std::size_t j = 0; j < m; ++j) dst[j][c] = channel[j];
        }
      } else {
        for (std::uint64_t k = rows.offset[row]; k < rows.offset[row + 1]; ++k)
          dst[rows.index[k]] = {rows.value[3 * k], rows.value[3 * k + 1], rows.value[3 * k + 2]};
      }
    }
    csv << "j,d_r,d_g,d_b,o_r,o_g,o_b\n";
    for (std::size_t j = 0; j < m; ++j)
      csv << j << ',' << d[j].x << ',' << d[j].y << ',' << d[j].z << ',' << o[j].x << ',' << o[j].y << ',' << o[j].z << '\n';
  } else {
    throw UsageError("--decode-row needs a transport, edit or cedit file; " + f.path() + " is of kind '" + f.kind() + "'");
  }
  csv.close();
  if (!csv) throw RuntimeError(path, "write failed");
  out.commit();
}

}  // namespace icheat
