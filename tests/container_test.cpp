// Container round trip and verification of every header and section field.
#include <gtest/gtest.h>

#include <cstring>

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
