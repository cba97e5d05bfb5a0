// Resampling of float images: area-weighted box filter down, bilinear up.
#include "io/float_image.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace icheat {
namespace {

// One axis: output pixel o covers input [o·scale, (o+1)·scale); its taps and weights (sum 1).
struct Taps {
  std::vector<std::size_t> begin;  // into index/weight, one past the last output's
  std::vector<int> index;
  std::vector<double> weight;
};

Taps axis_taps(int in, int out) {
  Taps t;
  double scale = double(in) / double(out);
  t.begin.push_back(0);
  for (int o = 0; o < out; ++o) {
    if (scale >= 1.0) {
      double a = o * scale, b = (o + 1) * scale;
      for (int i = int(std::floor(a)); i < int(std::ceil(b)) && i < in; ++i) {
        double overlap = std::min(b, double(i + 1)) - std::max(a, double(i));
        if (overlap > 0) {
          t.index.push_back(i);
          t.weight.push_back(overlap / scale);
        }
      }
    } else {
      // Centre of output pixel o in input pixel coordinates, clamped to the outer centres.
      double x = std::clamp((o + 0.5) * scale - 0.5, 0.0, double(in - 1));
      int i0 = int(std::floor(x));
      int i1 = std::min(i0 + 1, in - 1);
      double f = x - i0;
      t.index.push_back(i0);
      t.weight.push_back(1.0 - f);
      if (i1 != i0) {
        t.index.push_back(i1);
        t.weight.push_back(f);
      }
    }
    t.begin.push_back(t.index.size());
  }
  return t;
}

}  // namespace

FloatImage resample(const FloatImage& image, int w, int h) {
  if (w <= 0 || h <= 0 || image.width <= 0 || image.height <= 0)
    throw std::invalid_argument("resample: empty image or size");
  if (w == image.width && h == image.height) return image;
  std::size_t k = std::size_t(image.channels);
  Taps tx = axis_taps(image.width, w), ty = axis_taps(image.height, h);
  // Separable: rows first (width w, input height), then columns.
  std::vector<double> rows(std::size_t(w) * std::size_t(image.height) * k, 0.0);
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < w; ++x)
      for (std::size_t t = tx.begin[std::size_t(x)]; t < tx.begin[std::size_t(x) + 1]; ++t) {
        const float* src = &image.pixels[(std::size_t(y) * std::size_t(image.width) + std::size_t(tx.index[t])) * k];
        double* dst = &rows[(std::size_t(y) * std::size_t(w) + std::size_t(x)) * k];
        for (std::size_t c = 0; c < k; ++c) dst[c] += tx.weight[t] * double(src[c]);
      }
  FloatImage out;
  out.width = w;
  out.height = h;
  out.channels = image.channels;
  out.channel_names = image.channel_names;
  out.pixels.assign(std::size_t(w) * std::size_t(h) * k, 0.0f);
  std::vector<double> acc(k);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      std::fill(acc.begin(), acc.end(), 0.0);
      for (std::size_t t = ty.begin[std::size_t(y)]; t < ty.begin[std::size_t(y) + 1]; ++t) {
        const double* src = &rows[(std::size_t(ty.index[t]) * std::size_t(w) + std::size_t(x)) * k];
        for (std::size_t c = 0; c < k; ++c) acc[c] += ty.weight[t] * src[c];
      }
      float* dst = &out.pixels[(std::size_t(y) * std::size_t(w) + std::size_t(x)) * k];
      for (std::size_t c = 0; c < k; ++c) dst[c] = float(acc[c]);
    }
  return out;
}

bool same_aspect(const FloatImage& image, int w, int h) {
  // Either size is the other's aspect ratio to a pixel (1366x768 is 16:9: 1365.3 pixels wide).
  double W = image.width, H = image.height;
  return std::abs(double(w) - double(h) * W / H) <= 1.0 || std::abs(W - H * double(w) / double(h)) <= 1.0;
}

}  // namespace icheat
