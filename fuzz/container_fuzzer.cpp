// libFuzzer target: Container::from_bytes and inspect's summaries and dumps over arbitrary
// bytes. A malformed input may only end in InputError; anything else escaping is a bug.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <sstream>
#include <vector>

#include "core/error.h"
#include "core/hash.h"
#include "io/container.h"
#include "io/inspect.h"

namespace {

using namespace icheat;
using namespace icheat::container_layout;
using Bytes = std::vector<std::byte>;

std::uint64_t get_u64(const Bytes& b, std::size_t at) {
  std::uint64_t v;
  std::memcpy(&v, b.data() + at, 8);
  return v;
}
void put_u64(Bytes& b, std::size_t at, std::uint64_t v) { std::memcpy(b.data() + at, &v, 8); }
bool in_bounds(const Bytes& b, std::uint64_t offset, std::uint64_t size) {
  return offset <= b.size() && size <= b.size() - offset;
}

// Recomputes every checksum the input's own fields point at. Random mutations almost never
// keep 64-bit checksums valid, so without this the fuzzer would only ever reach the first
// checksum test; resealed, it explores the JSON, table and section checks behind them.
void reseal(Bytes& b) {
  if (b.size() < kFileHeaderSize) return;
  std::uint64_t json_offset = get_u64(b, kOffJsonOffset), json_size = get_u64(b, kOffJsonSize);
  if (in_bounds(b, json_offset, json_size)) put_u64(b, kOffJsonChecksum, hash_bytes(b.data() + json_offset, json_size));
  std::uint64_t table = get_u64(b, kOffTableOffset);
  std::uint32_t count;
  std::memcpy(&count, b.data() + kOffSectionCount, 4);
  if (table <= b.size() && count <= (b.size() - table) / kSectionEntrySize) {
    for (std::uint32_t i = 0; i < count; ++i) {
      std::size_t entry = table + std::size_t(i) * kSectionEntrySize;
      std::uint64_t offset = get_u64(b, entry + kOffOffset), size = get_u64(b, entry + kOffSize);
      if (in_bounds(b, offset, size)) put_u64(b, entry + kOffChecksum, hash_bytes(b.data() + offset, size));
    }
    put_u64(b, kOffTableChecksum, hash_bytes(b.data() + table, std::size_t(count) * kSectionEntrySize));
  }
  put_u64(b, kOffHeaderChecksum, hash_bytes(b.data(), kOffHeaderChecksum));
}

// What `inspect FILE`, `inspect --json FILE` and `inspect --section` do with a file.
void exercise(Bytes bytes) {
  try {
    Container c = Container::from_bytes(std::move(bytes), "fuzz.bin");
    std::ostringstream sink;
    print_summary(sink, c);
    sink << summary_json(c).dump(2);
    for (const SectionInfo& s : c.sections()) {
      ArrayView view = section_view(c, s.name);
      print_values(sink, view, 64);
      sink << values_json(view, 64).dump();
      if (view.count() <= 4096) write_csv(sink, view);
      if (s.shape.size() >= 2 && s.shape[0] > 0) print_values(sink, section_view(c, s.name, s.shape[0] - 1), 64);
    }
  } catch (const InputError&) {
    // The expected outcome for a malformed file.
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Bytes bytes(reinterpret_cast<const std::byte*>(data), reinterpret_cast<const std::byte*>(data) + size);
  exercise(bytes);
  reseal(bytes);
  exercise(std::move(bytes));
  return 0;
}
