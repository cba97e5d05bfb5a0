// The one binary container every tool reads and writes (DESIGN §6): magic, version,
// kind, a JSON header and named, typed, aligned, checksummed sections. Little-endian.
//
// Layout (all offsets from the start of the file):
//   [0, 96)        FileHeader (below)
//   json_offset    UTF-8 JSON header, json_size bytes
//   table_offset   section_count × SectionEntry (128 bytes each)
//   sections       each at a 64-byte aligned offset
// Checksums are XXH3-64 of the bytes they cover (a section's as stored); the file header's
// own checksum covers its first 88 bytes. Since 1.1 a section may be stored zstd-compressed
// (its entry's codec byte; 1.0 files have 0 there): the entry's size is then the stored
// size and the shape gives the decoded one. Readers decode such sections once, on open.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace icheat {

// Magic and version in one place (OpenEXR ImfVersion.h style).
inline constexpr unsigned char kContainerMagic[8] = {0x89, 'I', 'C', 'H', 'E', 'A', 'T', '\n'};
inline constexpr std::uint16_t kContainerMajor = 1;
// 1.1: per-section codec byte. 1.2: edit files carry their keyframe's view samples. 1.3: transport rows packed
// (transport/packed_rows.h; 1.0–1.2 transports, float rows, stay readable).
inline constexpr std::uint16_t kContainerMinor = 3;
inline constexpr std::size_t kFileHeaderSize = 96;
inline constexpr std::size_t kSectionEntrySize = 128;
inline constexpr std::size_t kSectionAlignment = 64;
inline constexpr std::size_t kMaxKindLength = 15;
inline constexpr std::size_t kMaxSectionNameLength = 63;
inline constexpr std::size_t kMaxDims = 4;

// Byte offsets of the fixed fields of the layout above. Public so that tools which build
// deliberately broken files (tests/fixtures, fuzz/) patch fields without restating the format.
namespace container_layout {
// The file header.
enum : std::size_t {
  kOffMagic = 0, kOffMajor = 8, kOffMinor = 10, kOffHeaderSize = 12, kOffKind = 16, kOffFileSize = 32,
  kOffJsonOffset = 40, kOffJsonSize = 48, kOffTableOffset = 56, kOffSectionCount = 64,
  kOffJsonChecksum = 72, kOffTableChecksum = 80, kOffHeaderChecksum = 88,
};
// A section entry.
enum : std::size_t { kOffName = 0, kOffDType = 64, kOffNDim = 65, kOffCodec = 66, kOffShape = 72, kOffOffset = 104,
                     kOffSize = 112, kOffChecksum = 120 };
}  // namespace container_layout

enum class DType : std::uint8_t { U8 = 1, I8, U16, I16, U32, I32, U64, I64, F16, F32, F64 };
// How a section's bytes are stored.
enum class Codec : std::uint8_t { kRaw = 0, kZstd = 1 };
const char* codec_name(Codec codec);
// The largest decoded size of a compressed section a reader accepts (it is allocated on open).
inline constexpr std::uint64_t kMaxDecodedSectionBytes = std::uint64_t{1} << 30;

std::size_t dtype_size(DType dtype);
const char* dtype_name(DType dtype);
bool dtype_valid(std::uint8_t code);
// "[2,3,4]", for messages.
std::string shape_text(std::span<const std::uint64_t> shape);
// Kinds and section names are printable ASCII without spaces: they appear in messages,
// tables, JSON and on command lines (--section NAME), so arbitrary bytes are refused.
bool is_container_name(std::string_view name);

template <class T>
constexpr DType dtype_of();
template <> constexpr DType dtype_of<std::uint8_t>() { return DType::U8; }
template <> constexpr DType dtype_of<std::int8_t>() { return DType::I8; }
template <> constexpr DType dtype_of<std::uint16_t>() { return DType::U16; }
template <> constexpr DType dtype_of<std::int16_t>() { return DType::I16; }
template <> constexpr DType dtype_of<std::uint32_t>() { return DType::U32; }
template <> constexpr DType dtype_of<std::int32_t>() { return DType::I32; }
template <> constexpr DType dtype_of<std::uint64_t>() { return DType::U64; }
template <> constexpr DType dtype_of<std::int64_t>() { return DType::I64; }
template <> constexpr DType dtype_of<float>() { return DType::F32; }
template <> constexpr DType dtype_of<double>() { return DType::F64; }

struct SectionInfo {
  std::string name;
  DType dtype = DType::U8;
  std::vector<std::uint64_t> shape;
  std::uint64_t offset = 0;
  std::uint64_t size = 0;         // decoded bytes: count() × dtype size
  Codec codec = Codec::kRaw;
  std::uint64_t stored_size = 0;  // bytes in the file (== size when raw)
  std::uint64_t checksum = 0;     // of the stored bytes
  std::uint64_t count() const;  // product of the shape
};

class ContainerWriter {
 public:
  ContainerWriter(std::string kind, nlohmann::json header);
  nlohmann::json& header() { return header_; }

  // Sections are copied when added...
  template <class T>
  void add(const std::string& name, std::span<const T> values, std::vector<std::uint64_t> shape = {}) {
    if (shape.empty()) shape = {values.size()};
    add_bytes(name, dtype_of<T>(), std::move(shape), std::as_bytes(values), false);
  }
  template <class T>
  void add(const std::string& name, const std::vector<T>& values, std::vector<std::uint64_t> shape = {}) {
    add(name, std::span<const T>(values), std::move(shape));
  }
  // ...or borrowed: the caller keeps `values` alive and unchanged until write() or serialize()
  // returns. For the big sections (transport coefficients: gigabytes at 640x480 × 65536),
  // which would otherwise be held twice.
  template <class T>
  void add_borrowed(const std::string& name, std::span<const T> values, std::vector<std::uint64_t> shape = {}) {
    if (shape.empty()) shape = {values.size()};
    add_bytes(name, dtype_of<T>(), std::move(shape), std::as_bytes(values), true);
  }
  void add_bytes(const std::string& name, DType dtype, std::vector<std::uint64_t> shape,
                 std::span<const std::byte> bytes, bool borrow = false);
  // ...or compressed with zstd now (kept raw when that is not smaller): for small, regular
  // sections such as a cedit's culled rows (5.85 MB raw, 1.8 MB compressed at paper scale).
  template <class T>
  void add_compressed(const std::string& name, std::span<const T> values, std::vector<std::uint64_t> shape = {}) {
    if (shape.empty()) shape = {values.size()};
    add_compressed_bytes(name, dtype_of<T>(), std::move(shape), std::as_bytes(values));
  }
  template <class T>
  void add_compressed(const std::string& name, const std::vector<T>& values, std::vector<std::uint64_t> shape = {}) {
    add_compressed(name, std::span<const T>(values), std::move(shape));
  }
  void add_compressed_bytes(const std::string& name, DType dtype, std::vector<std::uint64_t> shape,
                            std::span<const std::byte> bytes);

  std::vector<std::byte> serialize() const;
  // Atomic: temporary name, then rename (core/atomic_file.h). Streams the sections to the
  // file without assembling the whole image in memory.
  void write(const std::string& path) const;

 private:
  struct Pending {
    SectionInfo info;
    std::vector<std::byte> owned;         // the copy, unless borrowed
    std::span<const std::byte> borrowed;  // the caller's data
    bool is_borrowed = false;
    // Resolved on use, never stored as a span into `owned`: sections_ may move its elements.
    std::span<const std::byte> bytes() const { return is_borrowed ? borrowed : std::span<const std::byte>(owned); }
  };
  // The file as byte ranges in order: `prefix` (file header, JSON, table; filled here),
  // then each section's bytes and its zero padding.
  std::vector<std::span<const std::byte>> layout(std::vector<std::byte>& prefix) const;
  std::string kind_;
  nlohmann::json header_;
  std::vector<Pending> sections_;
};

// A verified, read-only view of a container file (memory-mapped).
class Container {
 public:
  // Opens and fully verifies `path`; if `expected_kind` is not empty the kind must match.
  // Every failure is an InputError naming the file, the section and the fact.
  static Container open(const std::string& path, std::string_view expected_kind = {});
  // Verifies an in-memory image (the fuzzer's entry point); `label` names it in errors.
  static Container from_bytes(std::vector<std::byte> bytes, const std::string& label,
                              std::string_view expected_kind = {});

  const std::string& path() const { return path_; }
  const std::string& kind() const { return kind_; }
  std::uint16_t version_major() const { return major_; }
  std::uint16_t version_minor() const { return minor_; }
  const nlohmann::json& header() const { return header_; }
  const std::vector<SectionInfo>& sections() const { return sections_; }
  std::uint64_t file_size() const { return size_; }
  // Identifies the file's whole content without hashing it again: the file header's checksum,
  // which covers the JSON's and the section table's checksums, and the table holds every
  // section's. Tools record it as an input's "file hash" and compare it to match files.
  std::uint64_t content_hash() const { return content_hash_; }
  // What keeps the mapping and the decoded sections alive: for arrays that borrow a
  // section's bytes (SharedArray).
  std::shared_ptr<const void> storage() const { return storage_; }

  const SectionInfo* find(std::string_view name) const;
  // Throws "missing section 'name'" when absent.
  const SectionInfo& section(std::string_view name) const;
  std::span<const std::byte> bytes(const SectionInfo& section) const;

  // Typed view; the dtype must match and, if given, the number of dimensions.
  // Views point into the mapping: calling them on a temporary would dangle.
  template <class T>
  std::span<const T> view(std::string_view name, int ndim = -1) const&& = delete;
  template <class T>
  std::span<const T> view(std::string_view name, int ndim = -1) const& {
    const SectionInfo& s = section(name);
    check_view(s, dtype_of<T>(), ndim);
    return {reinterpret_cast<const T*>(bytes(s).data()), static_cast<std::size_t>(s.count())};
  }
  // A required header field; throws "header has no 'key'" when absent.
  const nlohmann::json& header_field(const std::string& key) const;

 private:
  void verify(std::string_view expected_kind);
  void check_view(const SectionInfo& s, DType dtype, int ndim) const;
  struct Storage {
    std::shared_ptr<void> file;                           // the mapping (or buffer)
    std::vector<std::unique_ptr<std::byte[]>> decoded;  // the compressed sections, decoded
  };
  std::string path_;
  std::shared_ptr<Storage> storage_;
  std::vector<const std::byte*> section_data_;  // each section's (decoded) bytes, parallel to sections_
  const std::byte* data_ = nullptr;
  std::uint64_t size_ = 0;
  std::uint64_t content_hash_ = 0;
  std::string kind_;
  std::uint16_t major_ = 0, minor_ = 0;
  nlohmann::json header_;
  std::vector<SectionInfo> sections_;
};

// Which input a container was made from, as its header records it: "<what>_content_hash", the input's
// Container::content_hash (this toolchain), or the legacy "<what>_file_hash", XXH3-64 of the whole input file
// (container 1.0 files and early 1.1 ones; checked by hashing the input file again, so old shots keep working).
struct RecordedInput {
  std::string key;       // the header key that recorded it
  std::string recorded;  // hex, as recorded
  std::string actual;    // hex, of `input` by the same definition
  bool matches() const { return recorded == actual; }
};
// Empty when `recorder`'s header records neither key.
std::optional<RecordedInput> recorded_input(const Container& recorder, const std::string& what, const Container& input);
// Throws InputError naming `recorder` when its header records another `what` than `input`:
// "<fact> (<key> <recorded>, <input> has <actual>)"; also when it records none and `required`.
// The same for the scene a file was made from (its header's "scene_hash", hex64 of the scene
// file's content): "was made from another scene (scene hash <recorded>, <scene> has <actual>)".
void check_made_from_scene(const Container& recorder, std::uint64_t scene_hash, const std::string& scene_path,
                           bool required);
void check_made_from(const Container& recorder, const std::string& what, const Container& input,
                     const std::string& fact, bool required);
// The header key and value a tool records for an input container.
std::string content_hash_key(const std::string& what);
std::string content_hash_hex(const Container& input);

}  // namespace icheat
