// Container writer, memory-mapped reader and verifier.
#include "io/container.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <zstd.h>

#include <cstring>
#include <limits>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/hash.h"

namespace icheat {
namespace {

static_assert(std::endian::native == std::endian::little, "the container is little-endian; port the codec");

void put_u16(std::byte* p, std::uint16_t v) { std::memcpy(p, &v, 2); }
void put_u32(std::byte* p, std::uint32_t v) { std::memcpy(p, &v, 4); }
void put_u64(std::byte* p, std::uint64_t v) { std::memcpy(p, &v, 8); }
std::uint16_t get_u16(const std::byte* p) { std::uint16_t v; std::memcpy(&v, p, 2); return v; }
std::uint32_t get_u32(const std::byte* p) { std::uint32_t v; std::memcpy(&v, p, 4); return v; }
std::uint64_t get_u64(const std::byte* p) { std::uint64_t v; std::memcpy(&v, p, 8); return v; }

std::uint64_t align_up(std::uint64_t x) { return (x + kSectionAlignment - 1) / kSectionAlignment * kSectionAlignment; }

using namespace container_layout;

// Linux 5.14's MADV_POPULATE_READ, for C libraries whose headers predate it (an older kernel refuses it).
#ifdef MADV_POPULATE_READ
constexpr int kMadvisePopulateRead = MADV_POPULATE_READ;
#else
constexpr int kMadvisePopulateRead = 22;
#endif

}  // namespace

bool is_container_name(std::string_view name) {
  if (name.empty()) return false;
  for (char c : name)
    if (c < 0x21 || c > 0x7e) return false;
  return true;
}

std::string shape_text(std::span<const std::uint64_t> shape) {
  // append(), not "," + to_string(): GCC 12 warns falsely (-Wrestrict) on the latter.
  std::string s = "[";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    if (i) s += ',';
    s += std::to_string(shape[i]);
  }
  return s += ']';
}

std::size_t dtype_size(DType d) {
  switch (d) {
    case DType::U8: case DType::I8: return 1;
    case DType::U16: case DType::I16: case DType::F16: return 2;
    case DType::U32: case DType::I32: case DType::F32: return 4;
    case DType::U64: case DType::I64: case DType::F64: return 8;
  }
  return 0;
}

const char* dtype_name(DType d) {
  switch (d) {
    case DType::U8: return "u8"; case DType::I8: return "i8"; case DType::U16: return "u16";
    case DType::I16: return "i16"; case DType::U32: return "u32"; case DType::I32: return "i32";
    case DType::U64: return "u64"; case DType::I64: return "i64"; case DType::F16: return "f16";
    case DType::F32: return "f32"; case DType::F64: return "f64";
  }
  return "?";
}

const char* codec_name(Codec codec) { return codec == Codec::kZstd ? "zstd" : "raw"; }

bool dtype_valid(std::uint8_t code) { return code >= 1 && code <= static_cast<std::uint8_t>(DType::F64); }

std::uint64_t SectionInfo::count() const {
  std::uint64_t n = 1;
  for (auto d : shape) n *= d;
  return n;
}

ContainerWriter::ContainerWriter(std::string kind, nlohmann::json header)
    : kind_(std::move(kind)), header_(std::move(header)) {
  if (kind_.size() > kMaxKindLength || !is_container_name(kind_))
    throw std::logic_error("container kind must be 1-15 printable ASCII characters: " + kind_);
  if (header_.is_null()) header_ = nlohmann::json::object();
  if (!header_.is_object()) throw std::logic_error("container header must be a JSON object");
}

void ContainerWriter::add_bytes(const std::string& name, DType dtype, std::vector<std::uint64_t> shape,
                                std::span<const std::byte> bytes, bool borrow) {
  if (name.size() > kMaxSectionNameLength || !is_container_name(name))
    throw std::logic_error("section name must be 1-63 printable ASCII characters: " + name);
  if (shape.empty() || shape.size() > kMaxDims) throw std::logic_error("section rank out of range: " + name);
  for (auto& s : sections_)
    if (s.info.name == name) throw std::logic_error("duplicate section: " + name);
  Pending p;
  p.info.name = name;
  p.info.dtype = dtype;
  p.info.shape = std::move(shape);
  p.info.size = bytes.size();
  if (p.info.count() * dtype_size(dtype) != bytes.size())
    throw std::logic_error("section " + name + ": shape " + shape_text(p.info.shape) + " does not match " +
                           std::to_string(bytes.size()) + " bytes");
  p.is_borrowed = borrow;
  if (borrow)
    p.borrowed = bytes;
  else
    p.owned.assign(bytes.begin(), bytes.end());
  p.info.stored_size = p.bytes().size();
  p.info.checksum = hash_bytes(p.bytes());
  sections_.push_back(std::move(p));
}

void ContainerWriter::add_compressed_bytes(const std::string& name, DType dtype, std::vector<std::uint64_t> shape,
                                           std::span<const std::byte> bytes) {
  if (bytes.size() > kMaxDecodedSectionBytes)
    throw std::logic_error("section " + name + ": too large to store compressed");
  std::vector<std::byte> packed(ZSTD_compressBound(bytes.size()));
  // zstd's default level 3: the paper-scale Fig. 2(b) cedit 3.2x smaller than raw in 0.04 s (level 9: 3.5x in
  // 0.11 s; level 19: 3.8x in 2.2 s), so compress-edits stays well under a second.
  std::size_t n = ZSTD_compress(packed.data(), packed.size(), bytes.data(), bytes.size(), 3);
  if (ZSTD_isError(n)) throw RuntimeError("", std::string("zstd: ") + ZSTD_getErrorName(n));
  bool smaller = n < bytes.size();  // else incompressible: stored raw
  add_bytes(name, dtype, std::move(shape), bytes, smaller);  // checks the name and shape; a copy when raw
  if (!smaller) return;
  packed.resize(n);
  Pending& p = sections_.back();
  p.owned = std::move(packed);
  p.is_borrowed = false;
  p.info.codec = Codec::kZstd;
  p.info.stored_size = n;
  p.info.checksum = hash_bytes(p.bytes());
}

std::vector<std::span<const std::byte>> ContainerWriter::layout(std::vector<std::byte>& prefix) const {
  static constexpr std::byte kZeros[kSectionAlignment] = {};
  std::string json_text = header_.dump();
  std::uint64_t json_offset = kFileHeaderSize;
  std::uint64_t table_offset = align_up(json_offset + json_text.size());
  std::uint64_t cursor = align_up(table_offset + sections_.size() * kSectionEntrySize);
  std::vector<std::uint64_t> offsets;
  for (auto& s : sections_) {
    offsets.push_back(cursor);
    cursor = align_up(cursor + s.bytes().size());
  }
  std::uint64_t file_size = cursor;
  std::uint64_t prefix_size = sections_.empty() ? file_size : offsets[0];
  prefix.assign(prefix_size, std::byte{0});
  std::byte* base = prefix.data();
  std::memcpy(base + json_offset, json_text.data(), json_text.size());
  std::vector<std::span<const std::byte>> pieces{std::span<const std::byte>(prefix)};
  for (std::size_t i = 0; i < sections_.size(); ++i) {
    const auto& s = sections_[i];
    std::byte* e = base + table_offset + i * kSectionEntrySize;
    std::memcpy(e + kOffName, s.info.name.data(), s.info.name.size());
    e[kOffDType] = static_cast<std::byte>(s.info.dtype);
    e[kOffNDim] = static_cast<std::byte>(s.info.shape.size());
    e[kOffCodec] = static_cast<std::byte>(s.info.codec);
    for (std::size_t d = 0; d < s.info.shape.size(); ++d) put_u64(e + kOffShape + 8 * d, s.info.shape[d]);
    put_u64(e + kOffOffset, offsets[i]);
    put_u64(e + kOffSize, s.bytes().size());
    put_u64(e + kOffChecksum, s.info.checksum);
    pieces.push_back(s.bytes());
    std::uint64_t end = offsets[i] + s.bytes().size();
    pieces.push_back(std::span<const std::byte>(kZeros, align_up(end) - end));
  }
  std::memcpy(base + kOffMagic, kContainerMagic, 8);
  put_u16(base + kOffMajor, kContainerMajor);
  put_u16(base + kOffMinor, kContainerMinor);
  put_u32(base + kOffHeaderSize, kFileHeaderSize);
  std::memcpy(base + kOffKind, kind_.data(), kind_.size());
  put_u64(base + kOffFileSize, file_size);
  put_u64(base + kOffJsonOffset, json_offset);
  put_u64(base + kOffJsonSize, json_text.size());
  put_u64(base + kOffTableOffset, table_offset);
  put_u32(base + kOffSectionCount, static_cast<std::uint32_t>(sections_.size()));
  put_u64(base + kOffJsonChecksum, hash_bytes(base + json_offset, json_text.size()));
  put_u64(base + kOffTableChecksum, hash_bytes(base + table_offset, sections_.size() * kSectionEntrySize));
  put_u64(base + kOffHeaderChecksum, hash_bytes(base, kOffHeaderChecksum));
  return pieces;
}

std::vector<std::byte> ContainerWriter::serialize() const {
  std::vector<std::byte> prefix, out;
  for (auto piece : layout(prefix)) out.insert(out.end(), piece.begin(), piece.end());
  return out;
}

void ContainerWriter::write(const std::string& path) const {
  std::vector<std::byte> prefix;
  write_file_atomically(path, layout(prefix));
}

Container Container::open(const std::string& path, std::string_view expected_kind) {
  Container c;
  c.path_ = path;
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw InputError(path, std::string("cannot open: ") + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    ::close(fd);
    throw InputError(path, "cannot stat");
  }
  c.size_ = static_cast<std::uint64_t>(st.st_size);
  if (c.size_ > 0) {
    void* map = ::mmap(nullptr, c.size_, PROT_READ, MAP_PRIVATE, fd, 0);
    ::close(fd);
    if (map == MAP_FAILED) throw RuntimeError(path, "cannot map file into memory");
    // Advice only, so failures are ignored. Huge pages: where the page cache holds the file in 2 MiB folios they
    // are mapped whole, and what is read from disk now is read into such folios, so a first touch costs one fault
    // per 2 MiB instead of one per 4 KiB (costly on virtual machines that shadow page tables).
    // Populated at once: every byte is read by the verification below, and the kernel maps the pages in bulk
    // faster than a fault per page.
    ::madvise(map, c.size_, MADV_HUGEPAGE);
    ::madvise(map, c.size_, kMadvisePopulateRead);
    std::uint64_t size = c.size_;
    c.storage_ = std::make_shared<Storage>();
    c.storage_->file = std::shared_ptr<void>(map, [size](void* p) { ::munmap(p, size); });
    c.data_ = static_cast<const std::byte*>(map);
  } else {
    ::close(fd);
  }
  c.verify(expected_kind);
  return c;
}

Container Container::from_bytes(std::vector<std::byte> bytes, const std::string& label,
                                std::string_view expected_kind) {
  Container c;
  c.path_ = label;
  auto buffer = std::make_shared<std::vector<std::byte>>(std::move(bytes));
  c.size_ = buffer->size();
  c.data_ = buffer->data();
  c.storage_ = std::make_shared<Storage>();
  c.storage_->file = buffer;
  c.verify(expected_kind);
  return c;
}

void Container::verify(std::string_view expected_kind) {
  auto fail = [&](const std::string& fact) { throw InputError(path_, fact); };
  if (size_ < 8 || std::memcmp(data_, kContainerMagic, 8) != 0) fail("not an icheat container (bad magic)");
  if (size_ < kFileHeaderSize)
    fail("truncated: " + std::to_string(size_) + " bytes, the file header alone is " +
         std::to_string(kFileHeaderSize));
  major_ = get_u16(data_ + kOffMajor);
  minor_ = get_u16(data_ + kOffMinor);
  if (major_ != kContainerMajor)
    fail("unsupported format version: found " + std::to_string(major_) + "." + std::to_string(minor_) +
         ", expected " + std::to_string(kContainerMajor) + ".x");
  if (get_u64(data_ + kOffHeaderChecksum) != hash_bytes(data_, kOffHeaderChecksum))
    fail("file header checksum mismatch (the header is corrupt)");
  content_hash_ = get_u64(data_ + kOffHeaderChecksum);
  if (get_u32(data_ + kOffHeaderSize) != kFileHeaderSize) fail("file header size field is not 96");
  const char* kind_chars = reinterpret_cast<const char*>(data_ + kOffKind);
  kind_.assign(kind_chars, strnlen(kind_chars, kMaxKindLength + 1));
  if (kind_.size() > kMaxKindLength) fail("kind field is not terminated");
  if (!is_container_name(kind_)) fail("kind field is empty or not printable ASCII");
  std::uint64_t declared_size = get_u64(data_ + kOffFileSize);
  if (declared_size != size_)
    fail(size_ < declared_size ? "truncated: " + std::to_string(size_) + " bytes of " + std::to_string(declared_size)
                               : "has " + std::to_string(size_ - declared_size) + " trailing bytes after the declared end");
  if (!expected_kind.empty() && kind_ != expected_kind)
    fail("is of kind '" + kind_ + "', expected kind '" + std::string(expected_kind) + "'");

  std::uint64_t json_offset = get_u64(data_ + kOffJsonOffset), json_size = get_u64(data_ + kOffJsonSize);
  if (json_offset > size_ || json_size > size_ - json_offset) fail("JSON header out of bounds");
  if (get_u64(data_ + kOffJsonChecksum) != hash_bytes(data_ + json_offset, json_size))
    fail("JSON header checksum mismatch");
  try {
    header_ = nlohmann::json::parse(reinterpret_cast<const char*>(data_ + json_offset),
                                    reinterpret_cast<const char*>(data_ + json_offset + json_size));
  } catch (const nlohmann::json::exception& e) {
    fail(std::string("JSON header does not parse: ") + e.what());
  }
  if (!header_.is_object()) fail("JSON header is not an object");

  std::uint64_t table_offset = get_u64(data_ + kOffTableOffset);
  std::uint64_t count = get_u32(data_ + kOffSectionCount);
  if (table_offset > size_ || count > (size_ - table_offset) / kSectionEntrySize) fail("section table out of bounds");
  if (get_u64(data_ + kOffTableChecksum) != hash_bytes(data_ + table_offset, count * kSectionEntrySize))
    fail("section table checksum mismatch");

  sections_.clear();
  section_data_.clear();
  for (std::uint64_t i = 0; i < count; ++i) {
    const std::byte* e = data_ + table_offset + i * kSectionEntrySize;
    SectionInfo s;
    const char* name = reinterpret_cast<const char*>(e + kOffName);
    std::size_t name_len = strnlen(name, kMaxSectionNameLength + 1);
    if (name_len > kMaxSectionNameLength || !is_container_name({name, name_len}))
      fail("section " + std::to_string(i) + " has a bad name (empty, unterminated or not printable ASCII)");
    s.name.assign(name, name_len);
    auto what = "section '" + s.name + "': ";
    auto code = static_cast<std::uint8_t>(e[kOffDType]);
    if (!dtype_valid(code)) fail(what + "unknown dtype code " + std::to_string(code));
    s.dtype = static_cast<DType>(code);
    auto ndim = static_cast<std::uint8_t>(e[kOffNDim]);
    if (ndim == 0 || ndim > kMaxDims) fail(what + "rank " + std::to_string(ndim) + " out of range 1..4");
    std::uint64_t elements = 1;
    for (int d = 0; d < ndim; ++d) {
      std::uint64_t extent = get_u64(e + kOffShape + 8 * d);
      if (extent != 0 && elements > std::numeric_limits<std::uint64_t>::max() / 16 / extent)
        fail(what + "shape overflows");
      elements *= extent;
      s.shape.push_back(extent);
    }
    auto codec = static_cast<std::uint8_t>(e[kOffCodec]);
    if (codec > static_cast<std::uint8_t>(Codec::kZstd) || (minor_ == 0 && codec != 0))
      fail(what + "unknown codec " + std::to_string(codec));
    s.codec = static_cast<Codec>(codec);
    s.offset = get_u64(e + kOffOffset);
    s.stored_size = get_u64(e + kOffSize);
    s.checksum = get_u64(e + kOffChecksum);
    s.size = elements * dtype_size(s.dtype);
    if (s.codec == Codec::kRaw && s.size != s.stored_size)
      fail(what + "shape " + shape_text(s.shape) + " of " + dtype_name(s.dtype) + " needs " + std::to_string(s.size) +
           " bytes, entry says " + std::to_string(s.stored_size));
    if (s.codec == Codec::kZstd && s.size > kMaxDecodedSectionBytes)
      fail(what + "decodes to " + std::to_string(s.size) + " bytes, more than a compressed section may (" +
           std::to_string(kMaxDecodedSectionBytes) + ")");
    if (s.offset % kSectionAlignment != 0) fail(what + "offset " + std::to_string(s.offset) + " is not 64-byte aligned");
    if (s.offset > size_ || s.stored_size > size_ - s.offset)
      fail(what + "out of bounds: bytes " + std::to_string(s.offset) + ".." + std::to_string(s.offset + s.stored_size) +
           " of a " + std::to_string(size_) + "-byte file");
    if (hash_bytes(data_ + s.offset, s.stored_size) != s.checksum) fail(what + "checksum mismatch (data corrupt)");
    for (auto& other : sections_)
      if (other.name == s.name) fail(what + "appears twice");
    const std::byte* bytes = data_ + s.offset;
    if (s.codec == Codec::kZstd) {
      // The frame must declare exactly the shape's size, so nothing larger is ever allocated.
      unsigned long long declared = ZSTD_getFrameContentSize(bytes, s.stored_size);
      if (declared != s.size)
        fail(what + "zstd frame declares " +
             (declared == ZSTD_CONTENTSIZE_ERROR || declared == ZSTD_CONTENTSIZE_UNKNOWN ? std::string("no valid size")
                                                                                        : std::to_string(declared) + " bytes") +
             ", the shape needs " + std::to_string(s.size));
      auto decoded = std::make_unique_for_overwrite<std::byte[]>(std::max<std::size_t>(1, s.size));
      std::size_t n = ZSTD_decompress(decoded.get(), s.size, bytes, s.stored_size);
      if (ZSTD_isError(n) || n != s.size) fail(what + "zstd data do not decode (" +
                                               std::string(ZSTD_isError(n) ? ZSTD_getErrorName(n) : "short") + ")");
      bytes = decoded.get();
      storage_->decoded.push_back(std::move(decoded));
    }
    section_data_.push_back(bytes);
    sections_.push_back(std::move(s));
  }
}

const SectionInfo* Container::find(std::string_view name) const {
  for (auto& s : sections_)
    if (s.name == name) return &s;
  return nullptr;
}

const SectionInfo& Container::section(std::string_view name) const {
  if (auto* s = find(name)) return *s;
  throw InputError(path_, "missing section '" + std::string(name) + "' in this '" + kind_ + "' file");
}

std::span<const std::byte> Container::bytes(const SectionInfo& s) const {
  // `s` is one of sections_ (from find(), section() or sections()); a copy is looked up by name.
  std::size_t i = &s >= sections_.data() && &s < sections_.data() + sections_.size()
                      ? static_cast<std::size_t>(&s - sections_.data())
                      : static_cast<std::size_t>(&section(s.name) - sections_.data());
  return {section_data_[i], static_cast<std::size_t>(s.size)};
}

void Container::check_view(const SectionInfo& s, DType dtype, int ndim) const {
  if (s.dtype != dtype)
    throw InputError(path_, "section '" + s.name + "' has dtype " + dtype_name(s.dtype) + ", expected " +
                                dtype_name(dtype));
  if (ndim >= 0 && static_cast<int>(s.shape.size()) != ndim)
    throw InputError(path_, "section '" + s.name + "' has rank " + std::to_string(s.shape.size()) + ", expected " +
                                std::to_string(ndim));
}

const nlohmann::json& Container::header_field(const std::string& key) const {
  auto it = header_.find(key);
  if (it == header_.end()) throw InputError(path_, "header has no '" + key + "'");
  return *it;
}

std::string content_hash_key(const std::string& what) { return what + "_content_hash"; }

std::string content_hash_hex(const Container& input) { return hex64(input.content_hash()); }

std::optional<RecordedInput> recorded_input(const Container& recorder, const std::string& what, const Container& input) {
  const nlohmann::json& h = recorder.header();
  auto text = [&](const std::string& key) -> std::optional<std::string> {
    auto it = h.find(key);
    if (it == h.end()) return std::nullopt;
    if (!it->is_string()) throw InputError(recorder.path(), "header field '" + key + "' is not a string");
    return it->get<std::string>();
  };
  if (auto v = text(content_hash_key(what))) return RecordedInput{content_hash_key(what), *v, content_hash_hex(input)};
  if (auto v = text(what + "_file_hash")) return RecordedInput{what + "_file_hash", *v, hex64(hash_file(input.path()))};
  return std::nullopt;
}

void check_made_from(const Container& recorder, const std::string& what, const Container& input,
                     const std::string& fact, bool required) {
  auto made_from = recorded_input(recorder, what, input);
  if (!made_from) {
    if (required) throw InputError(recorder.path(), "header records no " + what + " ('" + content_hash_key(what) + "')");
    return;
  }
  if (!made_from->matches())
    throw InputError(recorder.path(), fact + " (" + made_from->key + " " + made_from->recorded + ", " + input.path() +
                                          " has " + made_from->actual + ")");
}

void check_made_from_scene(const Container& recorder, std::uint64_t scene_hash, const std::string& scene_path,
                           bool required) {
  auto it = recorder.header().find("scene_hash");
  if (it == recorder.header().end()) {
    if (required) throw InputError(recorder.path(), "header records no scene ('scene_hash')");
    return;
  }
  if (!it->is_string()) throw InputError(recorder.path(), "header field 'scene_hash' is not a string");
  std::string actual = hex64(scene_hash), recorded = it->get<std::string>();
  if (recorded != actual)
    throw InputError(recorder.path(), "was made from another scene (scene hash " + recorded + ", " + scene_path +
                                          " has " + actual + ")");
}

}  // namespace icheat
