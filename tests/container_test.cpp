// Container round trip and verification of every header and section field.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <random>
#include <vector>
#include <unistd.h>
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

// Compressed sections (1.1) read back bit for bit, smaller; a corrupt payload is caught by the checksum, and a
// payload whose checksum matches but which is not the zstd frame the shape needs is refused, not decoded into a
// wrong size. A 1.0 file (no codec byte) still reads; a codec byte in a 1.0 file is refused.
TEST(Container, CompressedSectionsRoundTripAndBadFramesAreRefused) {
  using namespace icheat::container_layout;
  std::vector<float> regular(20000);
  for (std::size_t k = 0; k < regular.size(); ++k) regular[k] = float(k % 37) * 0.25f;
  std::vector<std::uint16_t> noise(4096);
  std::mt19937 rng(3);
  for (auto& v : noise) v = static_cast<std::uint16_t>(rng());
  ContainerWriter w("cedit", {{"k", 1}});
  w.add_compressed("regular", regular, {10000, 2});
  w.add_compressed("noise", noise);  // incompressible: kept raw
  w.add("plain", std::vector<double>{1, 2, 3});
  auto bytes = w.serialize();
  EXPECT_LT(bytes.size(), regular.size() * sizeof(float) / 4);
  Container c = Container::from_bytes(bytes, "mem", "cedit");
  EXPECT_EQ(c.version_minor(), kContainerMinor);
  const SectionInfo& r = c.section("regular");
  EXPECT_EQ(r.codec, Codec::kZstd);
  EXPECT_EQ(r.size, regular.size() * sizeof(float));
  EXPECT_LT(r.stored_size, r.size / 10);
  auto back = c.view<float>("regular", 2);
  ASSERT_EQ(back.size(), regular.size());
  EXPECT_TRUE(std::equal(back.begin(), back.end(), regular.begin()));
  EXPECT_EQ(c.section("noise").codec, Codec::kRaw);
  auto noise_back = c.view<std::uint16_t>("noise");
  EXPECT_TRUE(std::equal(noise_back.begin(), noise_back.end(), noise.begin()));

  auto message = [](const std::vector<std::byte>& image) {
    try {
      Container::from_bytes(image, "mem");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  auto u64 = [](const std::byte* p) { std::uint64_t v; std::memcpy(&v, p, 8); return v; };
  auto put = [](std::byte* p, std::uint64_t v) { std::memcpy(p, &v, 8); };
  std::size_t table = u64(bytes.data() + kOffTableOffset);
  // "regular" is the first section: its entry is at the start of the table.
  // A corrupt payload byte: the checksum of the stored bytes.
  auto corrupt = bytes;
  corrupt[r.offset + r.stored_size / 2] ^= std::byte{0x21};
  EXPECT_NE(message(corrupt).find("section 'regular': checksum mismatch"), std::string::npos) << message(corrupt);
  // Rechecksummed tampering (what a buggy writer could produce): the entry, table and header checksums made to
  // match, so only the codec's own checks stand.
  auto rechecksum = [&](std::vector<std::byte>& image) {
    std::byte* e = image.data() + table;
    put(e + kOffChecksum, hash_bytes(image.data() + r.offset, u64(e + kOffSize)));
    std::size_t count = 3;
    put(image.data() + kOffTableChecksum, hash_bytes(image.data() + table, count * kSectionEntrySize));
    put(image.data() + kOffHeaderChecksum, hash_bytes(image.data(), kOffHeaderChecksum));
  };
  auto garbage = bytes;
  for (std::size_t k = 0; k < r.stored_size; ++k) garbage[r.offset + k] = std::byte{0x42};
  rechecksum(garbage);
  EXPECT_NE(message(garbage).find("section 'regular': zstd frame declares no valid size"), std::string::npos)
      << message(garbage);
  auto truncated = bytes;
  put(truncated.data() + table + kOffSize, r.stored_size - 8);
  rechecksum(truncated);
  EXPECT_NE(message(truncated).find("section 'regular': zstd data do not decode"), std::string::npos)
      << message(truncated);
  auto reshaped = bytes;
  put(reshaped.data() + table + kOffShape, 9999);  // the frame holds 10000 x 2 floats
  rechecksum(reshaped);
  EXPECT_NE(message(reshaped).find("zstd frame declares 80000 bytes, the shape needs 79992"), std::string::npos)
      << message(reshaped);
  auto codec = bytes;
  codec[table + kOffCodec] = std::byte{7};
  rechecksum(codec);
  EXPECT_NE(message(codec).find("section 'regular': unknown codec 7"), std::string::npos) << message(codec);
  // Version 1.0: the codec byte was padding. Raw sections read as ever; a zstd one is refused.
  auto v10 = bytes;
  v10[kOffMinor] = std::byte{0};
  rechecksum(v10);
  EXPECT_NE(message(v10).find("unknown codec 1"), std::string::npos) << message(v10);
  ContainerWriter old_writer("gather", {{"k", 2}});
  old_writer.add("plain", std::vector<double>{4, 5});
  auto old_bytes = old_writer.serialize();
  old_bytes[kOffMinor] = std::byte{0};
  put(old_bytes.data() + kOffHeaderChecksum, hash_bytes(old_bytes.data(), kOffHeaderChecksum));
  Container old = Container::from_bytes(old_bytes, "old", "gather");
  EXPECT_EQ(old.version_minor(), 0);
  EXPECT_EQ(old.view<double>("plain")[1], 5.0);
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
  std::vector<std::uint64_t (*)(const void*, std::size_t, std::uint64_t)> builds = {
      [](const void* data, std::size_t size, std::uint64_t seed) { return icheat::hash_bytes(data, size, seed); }};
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

// The parallel path (blocks' sums on all cores, folded in order) is XXH3-64 bit for bit: around every boundary it
// has (a block, a 32-block task, a window of 32 tasks, the last partial block and stripe), unaligned, and through
// hash_bytes above kParallelHashBytes; a flipped byte anywhere changes it.
TEST(Hash, ParallelPartsEqualLibxxhash) {
  std::mt19937_64 rng(11);
  std::vector<unsigned char> bytes((std::size_t{34} << 20) + 8192);
  for (auto& b : bytes) b = static_cast<unsigned char>(rng());
  std::vector<std::size_t> sizes = {241, 1023, 1024, 1025, 1088, 2047, 2048, 2049};
  for (std::size_t base : {std::size_t{1} << 20, std::size_t{32} << 20, icheat::kParallelHashBytes})
    for (std::size_t delta : {0, 1, 63, 64, 65, 1023, 1024, 1025})
      for (std::size_t n : {base - std::min(base, delta), base + delta}) sizes.push_back(n);
  for (std::size_t size : sizes)
    for (std::size_t start : {0u, 1u})
      ASSERT_EQ(icheat::detail::xxh3_parallel(bytes.data() + start, size), XXH3_64bits(bytes.data() + start, size))
          << "size " << size << " start " << start;
  std::size_t big = bytes.size() - 1;
  std::uint64_t whole = icheat::hash_bytes(bytes.data(), big);
  EXPECT_EQ(whole, XXH3_64bits(bytes.data(), big));
  for (std::size_t at : {std::size_t{0}, std::size_t{5} << 20, big / 2 + 3, big - 1}) {
    bytes[at] ^= 0x10;
    EXPECT_NE(icheat::hash_bytes(bytes.data(), big), whole) << "byte " << at;
    bytes[at] ^= 0x10;
  }
}

// A file whose section is hashed in parallel (mapped, advised for huge pages) reads back as written: the same section
// bytes, the same content hash as the in-memory image; a damaged byte near its end is refused naming the file.
TEST(Container, LargeFileReadsBackAndADamagedOneIsRefused) {
  std::vector<std::uint64_t> values(3 * kParallelHashBytes / 8 + 12345);
  std::mt19937_64 rng(3);
  for (auto& v : values) v = rng();
  ContainerWriter w("transport", {{"rows", 1}});
  w.add_borrowed("words", std::span<const std::uint64_t>(values));
  auto path = (std::filesystem::temp_directory_path() / ("icheat_large_" + std::to_string(::getpid()))).string();
  w.write(path);
  {
    Container c = Container::open(path, "transport");
    EXPECT_EQ(c.content_hash(), Container::from_bytes(w.serialize(), "mem").content_hash());
    auto words = c.view<std::uint64_t>("words");
    ASSERT_EQ(words.size(), values.size());
    EXPECT_EQ(std::memcmp(words.data(), values.data(), values.size() * 8), 0);
  }
  {
    std::FILE* f = std::fopen(path.c_str(), "r+b");
    ASSERT_NE(f, nullptr);
    std::fseek(f, -4096, SEEK_END);
    int byte = std::fgetc(f);
    std::fseek(f, -4096, SEEK_END);
    std::fputc(byte ^ 1, f);
    std::fclose(f);
  }
  try {
    Container::open(path, "transport");
    ADD_FAILURE() << "a damaged file was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(e.describe().find(path + ": section 'words': checksum mismatch"), std::string::npos) << e.describe();
  }
  std::filesystem::remove(path);
}

// check_made_from: a matching content hash passes; another is refused naming the key, both values and the input;
// a header that records none is refused only where the record is required.
TEST(Container, MadeFromChecksNameTheKeyBothHashesAndTheInput) {
  ContainerWriter gather_writer("gather", {{"n", 1}});
  gather_writer.add("x", std::vector<double>{1});
  Container gather = Container::from_bytes(gather_writer.serialize(), "g.gather", "gather");
  auto recorder = [&](nlohmann::json header) {
    ContainerWriter w("transport", std::move(header));
    w.add("y", std::vector<double>{2});
    return Container::from_bytes(w.serialize(), "t.transport", "transport");
  };
  Container good = recorder({{content_hash_key("gather"), content_hash_hex(gather)}});
  EXPECT_NO_THROW(check_made_from(good, "gather", gather, "was made with another gather set", true));
  Container other = recorder({{content_hash_key("gather"), "0123456789abcdef"}});
  try {
    check_made_from(other, "gather", gather, "was made with another gather set", false);
    ADD_FAILURE() << "another gather set accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.describe(), "t.transport: was made with another gather set (gather_content_hash "
                                     "0123456789abcdef, g.gather has " + content_hash_hex(gather) + ")");
  }
  Container none = recorder({{"n", 2}});
  EXPECT_NO_THROW(check_made_from(none, "gather", gather, "was made with another gather set", false));
  EXPECT_THROW(check_made_from(none, "gather", gather, "was made with another gather set", true), InputError);
}
