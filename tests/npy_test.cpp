// .npy 1.0 encoding: magic, version, padded header dict, descriptors, shapes and data.
#include "io/npy.h"

#include <gtest/gtest.h>

#include <cstring>

using namespace icheat;

namespace {

// The header dict text of an .npy image, and where the data starts.
std::string header_of(const std::vector<std::byte>& npy, std::size_t* data_start = nullptr) {
  std::size_t length = std::size_t(npy[8]) | std::size_t(npy[9]) << 8;
  if (data_start) *data_start = 10 + length;
  return std::string(reinterpret_cast<const char*>(npy.data()) + 10, length);
}

}  // namespace

TEST(Npy, FloatMatrixLayout) {
  std::vector<float> values = {1, 2, 3, 4, 5, 6};
  std::vector<std::uint64_t> shape = {2, 3};
  auto npy = npy_bytes(DType::F32, shape, std::as_bytes(std::span(values)));
  ASSERT_GT(npy.size(), 10u);
  EXPECT_EQ(std::memcmp(npy.data(), "\x93NUMPY\x01\x00", 8), 0);
  std::size_t start = 0;
  std::string header = header_of(npy, &start);
  EXPECT_EQ(start % 64, 0u);  // numpy's own alignment, so the data can be memory-mapped
  EXPECT_EQ(header.rfind("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }", 0), 0u) << header;
  EXPECT_EQ(header.back(), '\n');
  ASSERT_EQ(npy.size(), start + sizeof(float) * values.size());
  EXPECT_EQ(std::memcmp(npy.data() + start, values.data(), sizeof(float) * values.size()), 0);
}

TEST(Npy, ShapeTuplesFollowPythonSyntax) {
  std::vector<std::uint8_t> five(5);
  std::vector<std::uint64_t> one_axis = {5};
  EXPECT_NE(header_of(npy_bytes(DType::U8, one_axis, std::as_bytes(std::span(five)))).find("'shape': (5,)"),
            std::string::npos);
  std::vector<std::uint8_t> scalar(1);
  EXPECT_NE(header_of(npy_bytes(DType::U8, {}, std::as_bytes(std::span(scalar)))).find("'shape': ()"),
            std::string::npos);
}

TEST(Npy, DescriptorsAreLittleEndianAndF16IsF2) {
  EXPECT_EQ(npy_descr(DType::F16), "<f2");
  EXPECT_EQ(npy_descr(DType::F32), "<f4");
  EXPECT_EQ(npy_descr(DType::F64), "<f8");
  EXPECT_EQ(npy_descr(DType::U8), "|u1");
  EXPECT_EQ(npy_descr(DType::I8), "|i1");
  EXPECT_EQ(npy_descr(DType::U16), "<u2");
  EXPECT_EQ(npy_descr(DType::I32), "<i4");
  EXPECT_EQ(npy_descr(DType::U64), "<u8");
  EXPECT_EQ(npy_descr(DType::I64), "<i8");
}

TEST(Npy, ShapeMustMatchData) {
  std::vector<float> values(5);
  std::vector<std::uint64_t> shape = {2, 3};
  EXPECT_THROW(npy_bytes(DType::F32, shape, std::as_bytes(std::span(values))), std::logic_error);
}
