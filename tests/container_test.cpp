// Container round trip and verification of every header and section field.
#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <vector>
#include <xxhash.h>

#include "core/error.h"
#include "core/hash.h"
#include "io/container.h"

using namespace icheat;

TEST(Container, RoundTripKeepsHeaderShapesAndValues) {
  ContainerWriter w("gather", {{"count", 3}, {"tool", "test"}});
  std::vector<float> a = {1.f, 2.f, -3.5f, 4.f, 5.f, 6.f};
  std::vector<std::uint32_t> b = {7, 8, 9};
  w.add("a", a, {2, 3});
  w.add("b", b);
  auto c = Container::from_bytes(w.serialize(), "mem", "gather");
  EXPECT_EQ(c.kind(), "gather");
  EXPECT_EQ(c.header()["count"], 3);
  auto va = c.view<float>("a", 2);
  ASSERT_EQ(va.size(), 6u);
  EXPECT_EQ(va[2], -3.5f);
  EXPECT_EQ(c.section("a").shape, (std::vector<std::uint64_t>{2, 3}));
  EXPECT_EQ(c.view<std::uint32_t>("b")[2], 9u);
  for (auto& s : c.sections()) EXPECT_EQ(s.offset % kSectionAlignment, 0u);
}

TEST(Container, WrongDTypeOrMissingSectionIsInvalidInput) {
  ContainerWriter w("edit", {});
  w.add("x", std::vector<float>{1, 2});
  auto c = Container::from_bytes(w.serialize(), "mem");
  EXPECT_THROW(c.view<double>("x"), InputError);
  EXPECT_THROW(c.view<float>("y"), InputError);
  EXPECT_THROW(c.view<float>("x", 2), InputError);
}

TEST(Container, EveryCorruptedByteIsDetected) {
  ContainerWriter w("cedit", {{"k", 1}});
  w.add("x", std::vector<double>{1, 2, 3});
  auto good = w.serialize();
  // Flipping any byte of the header, JSON, table or payload must be caught (padding
  // bytes between regions are not covered, so skip them).
  auto c = Container::from_bytes(good, "mem");
  const auto& s = c.section("x");
  int detected = 0, tried = 0;
  for (std::size_t i = 0; i < good.size(); ++i) {
    bool payload = i >= s.offset && i < s.offset + s.size;
    bool header = i < kFileHeaderSize + c.header().dump().size();
    bool table = i >= 128 && i < 128 + kSectionEntrySize;  // table sits at the first aligned offset after JSON
    if (!payload && !header && !table) continue;
    auto bad = good;
    bad[i] ^= std::byte{0x5a};
    ++tried;
    try {
      Container::from_bytes(bad, "mem");
    } catch (const InputError&) {
      ++detected;
    }
  }
  EXPECT_GT(tried, 100);
  EXPECT_EQ(detected, tried);
}

TEST(Container, KindMismatchNamesBothKinds) {
  ContainerWriter w("gather", {});
  try {
    Container::from_bytes(w.serialize(), "f.gather", "transport");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.describe(), "f.gather: is of kind 'gather', expected kind 'transport'");
  }
}

// Found by fuzz/container_fuzzer: a section name with non-UTF-8 bytes passed the reader and
// made inspect's JSON summary throw. Names and kinds are printable ASCII on both sides now.
TEST(Container, NonPrintableNamesAreRejected) {
  using namespace container_layout;
  ContainerWriter w("edit", {});
  w.add("scale", std::vector<float>{1, 2});
  auto bytes = w.serialize();
  auto c = Container::from_bytes(bytes, "mem");
  std::uint64_t table;
  std::memcpy(&table, bytes.data() + kOffTableOffset, 8);
  bytes[table + kOffName + 1] = std::byte{0xff};
  std::uint64_t table_checksum = hash_bytes(bytes.data() + table, kSectionEntrySize);
  std::memcpy(bytes.data() + kOffTableChecksum, &table_checksum, 8);
  std::uint64_t header_checksum = hash_bytes(bytes.data(), kOffHeaderChecksum);
  std::memcpy(bytes.data() + kOffHeaderChecksum, &header_checksum, 8);
  try {
    Container::from_bytes(bytes, "mem");
    FAIL() << "a non-ASCII section name was accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.describe(), "mem: section 0 has a bad name (empty, unterminated or not printable ASCII)");
  }
  EXPECT_THROW(ContainerWriter("two words", {}), std::logic_error);
  EXPECT_THROW(w.add("bad\xff", std::vector<float>{1}), std::logic_error);
  EXPECT_THROW(w.add("", std::vector<float>{1}), std::logic_error);
}

// The checksums are XXH3-64 from xxHash's own definition whatever build hashes them: each per-instruction-set build
// this CPU can run gives libxxhash's value, on every length class of XXH3 (0-16, 17-128, 129-240, long inputs with
// and without a partial stripe and block) and on unaligned starts.
TEST(Hash, EveryInstructionSetBuildEqualsLibxxhash) {
  std::mt19937_64 rng(7);
  std::vector<unsigned char> bytes((1 << 20) + 4096);
  for (auto& b : bytes) b = static_cast<unsigned char>(rng());
  std::vector<std::uint64_t (*)(const void*, std::size_t, std::uint64_t)> builds = {icheat::detail::xxh3_sse2};
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx2")) builds.push_back(icheat::detail::xxh3_avx2);
  if (__builtin_cpu_supports("avx512f")) builds.push_back(icheat::detail::xxh3_avx512);
  std::vector<std::size_t> sizes;
  for (std::size_t n = 0; n <= 300; ++n) sizes.push_back(n);
  for (std::size_t n : {1023u, 1024u, 1025u, 4096u, 65535u, 1048576u, 1048576u + 4095u}) sizes.push_back(n);
  for (auto build : builds)
    for (std::size_t size : sizes)
      for (std::size_t start : {0u, 1u})
        for (std::uint64_t seed : {0ull, 0x9e3779b97f4a7c15ull}) {
          std::uint64_t expected = XXH3_64bits_withSeed(bytes.data() + start, size, seed);
          ASSERT_EQ(build(bytes.data() + start, size, seed), expected) << "size " << size << " start " << start;
        }
  EXPECT_EQ(icheat::hash_bytes(bytes.data(), bytes.size()), XXH3_64bits(bytes.data(), bytes.size()));
}
