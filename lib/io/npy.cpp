// .npy 1.0 writer: magic, version, a padded Python-dict header, then the raw little-endian data.
#include "io/npy.h"

#include <bit>
#include <cstring>
#include <stdexcept>

#include "core/atomic_file.h"

namespace icheat {
namespace {

static_assert(std::endian::native == std::endian::little, "the data is written as little-endian bytes");

constexpr char kNpyMagic[] = "\x93NUMPY";
constexpr std::size_t kNpyPrefix = 10;  // magic (6) + version (2) + header length (2)
// numpy itself pads the header so the data starts 64-byte aligned (mmap-friendly).
constexpr std::size_t kNpyAlignment = 64;

}  // namespace

std::string npy_descr(DType dtype) {
  switch (dtype) {
    case DType::U8:
      return "|u1";
    case DType::I8:
      return "|i1";
    case DType::U16:
      return "<u2";
    case DType::I16:
      return "<i2";
    case DType::U32:
      return "<u4";
    case DType::I32:
      return "<i4";
    case DType::U64:
      return "<u8";
    case DType::I64:
      return "<i8";
    case DType::F16:
      return "<f2";
    case DType::F32:
      return "<f4";
    case DType::F64:
      return "<f8";
  }
  throw std::logic_error("npy_descr: unknown dtype");
}

std::vector<std::byte> npy_bytes(DType dtype, std::span<const std::uint64_t> shape, std::span<const std::byte> data) {
  std::uint64_t count = 1;
  for (auto extent : shape) count *= extent;
  if (count * dtype_size(dtype) != data.size()) throw std::logic_error("npy_bytes: shape does not match the data size");

  // Python tuple syntax: "()" for a scalar, "(n,)" for one axis, "(a, b)" otherwise.
  std::string tuple = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) tuple += (i ? ", " : "") + std::to_string(shape[i]);
  if (shape.size() == 1) tuple += ",";
  tuple += ")";
  std::string header = "{'descr': '" + npy_descr(dtype) + "', 'fortran_order': False, 'shape': " + tuple + ", }";
  std::size_t total = (kNpyPrefix + header.size() + 1 + kNpyAlignment - 1) / kNpyAlignment * kNpyAlignment;
  header.append(total - kNpyPrefix - header.size() - 1, ' ');
  header += '\n';
  if (header.size() > 0xffff) throw std::logic_error("npy_bytes: header too long for format 1.0");

  std::vector<std::byte> out(kNpyPrefix + header.size() + data.size());
  std::memcpy(out.data(), kNpyMagic, 6);
  out[6] = std::byte{1};  // format 1.0
  out[7] = std::byte{0};
  out[8] = static_cast<std::byte>(header.size() & 0xff);
  out[9] = static_cast<std::byte>(header.size() >> 8);
  std::memcpy(out.data() + kNpyPrefix, header.data(), header.size());
  if (!data.empty()) std::memcpy(out.data() + kNpyPrefix + header.size(), data.data(), data.size());
  return out;
}

void write_npy(const std::string& path, DType dtype, std::span<const std::uint64_t> shape,
               std::span<const std::byte> data) {
  write_file_atomically(path, npy_bytes(dtype, shape, data));
}

}  // namespace icheat
