#include "mrf3d/util/binary_file.h"

#include <tbb/parallel_for.h>
#include <zlib.h>

#include <algorithm>
#include <fstream>
#include <limits>
#include <vector>

#include "mrf3d/util/atomic_write.h"
#include "mrf3d/util/error.h"

namespace mrf3d {

namespace {
constexpr char kMagic[8] = {'M', 'R', 'F', '3', 'D', 'B', 'I', 'N'};
constexpr std::size_t kMaxFormatLength = 255;

std::uint32_t crc_update(std::uint32_t crc, const void* data, std::size_t size) {
  return static_cast<std::uint32_t>(crc32_z(crc, static_cast<const Bytef*>(data), size));
}

void append_bytes(std::vector<std::uint8_t>& out, const void* data, std::size_t size) {
  if (size == 0) return;
  const std::size_t at = out.size();
  out.resize(at + size);
  std::memcpy(out.data() + at, data, size);
}

template <class T>
void append_pod(std::vector<std::uint8_t>& out, const T& v) {
  append_bytes(out, &v, sizeof(T));
}

template <class T>
T load_pod(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

// CRC over the header fields after the magic (name, version, length) and then the payload.
std::uint32_t container_crc(std::string_view format, std::uint32_t version, std::uint64_t length,
                            const std::uint8_t* payload) {
  std::uint32_t crc = static_cast<std::uint32_t>(crc32_z(0L, Z_NULL, 0));
  const auto name_length = static_cast<std::uint32_t>(format.size());
  crc = crc_update(crc, &name_length, sizeof(name_length));
  crc = crc_update(crc, format.data(), format.size());
  crc = crc_update(crc, &version, sizeof(version));
  crc = crc_update(crc, &length, sizeof(length));
  // Large payloads (a retrieval index: 186 MB) in parallel chunks, joined by crc32_combine: the same checksum.
  constexpr std::uint64_t kChunk = std::uint64_t{16} << 20;
  if (length < 2 * kChunk) return crc_update(crc, payload, static_cast<std::size_t>(length));
  const std::size_t chunks = static_cast<std::size_t>((length + kChunk - 1) / kChunk);
  const auto chunk_size = [&](std::size_t c) { return std::min(kChunk, length - c * kChunk); };
  std::vector<std::uint32_t> part(chunks);
  tbb::parallel_for(std::size_t{0}, chunks, [&](std::size_t c) {
    part[c] = crc_update(0, payload + c * kChunk, static_cast<std::size_t>(chunk_size(c)));  // 0: crc32's start
  });
  for (std::size_t c = 0; c < chunks; ++c)
    crc = static_cast<std::uint32_t>(crc32_combine64(crc, part[c], static_cast<z_off64_t>(chunk_size(c))));
  return crc;
}
}  // namespace

void BinaryWriter::write_bytes(const void* data, std::size_t size) { append_bytes(bytes_, data, size); }

void BinaryWriter::write_string(std::string_view s) {
  write_pod<std::uint64_t>(s.size());
  write_bytes(s.data(), s.size());
}

BinaryReader::BinaryReader(std::span<const std::uint8_t> payload, std::string source)
    : BinaryReader(payload.size(), std::move(source), [&](std::span<std::uint8_t> out) {
        if (!payload.empty()) std::memcpy(out.data(), payload.data(), payload.size());
      }) {}

BinaryReader::BinaryReader(std::size_t size, std::string source,
                           const std::function<void(std::span<std::uint8_t>)>& fill)
    : storage_(std::make_unique_for_overwrite<std::uint8_t[]>(size)),
      payload_(storage_.get()),
      size_(size),
      source_(std::move(source)) {
  fill(std::span<std::uint8_t>(storage_.get(), size));
}

void BinaryReader::fail(const std::string& position, const std::string& problem) const {
  throw InputError(source_, position, problem);
}

void BinaryReader::read_bytes(void* out, std::size_t size) {
  if (size > remaining())
    fail("payload byte " + std::to_string(position_),
         "truncated: needs " + std::to_string(size) + " more bytes, " + std::to_string(remaining()) + " left");
  if (size > 0) std::memcpy(out, payload_ + position_, size);
  position_ += size;
}

void BinaryReader::check_count(std::size_t at, std::uint64_t count, std::size_t element_size,
                               std::int64_t expected_count, std::string_view what) const {
  const std::string where = "payload byte " + std::to_string(at);
  if (expected_count >= 0 && count != static_cast<std::uint64_t>(expected_count))
    fail(where,
         std::string(what) + " has " + std::to_string(count) + " elements, expected " + std::to_string(expected_count));
  if (count > remaining() / element_size)
    fail(where, std::string(what) + " of " + std::to_string(count) + " elements runs past the end of the payload (" +
                    std::to_string(remaining()) + " bytes left)");
}

std::span<const std::uint8_t> BinaryReader::view_byte_vector(std::string_view what) {
  const std::size_t at = position_;
  const std::uint64_t count = read_pod<std::uint64_t>();
  check_count(at, count, 1, -1, what);
  const std::span<const std::uint8_t> view(payload_ + position_, static_cast<std::size_t>(count));
  position_ += view.size();
  return view;
}

std::string BinaryReader::read_string() {
  const std::size_t at = position_;
  const auto length = read_pod<std::uint64_t>();
  check_count(at, length, 1, -1, "string");
  std::string s(static_cast<std::size_t>(length), '\0');
  read_bytes(s.data(), s.size());
  return s;
}

void BinaryReader::expect_end() const {
  if (remaining() != 0)
    fail("payload byte " + std::to_string(position_), std::to_string(remaining()) + " unexpected trailing bytes");
}

std::vector<std::uint8_t> encode_binary_container(std::string_view format, std::uint32_t version,
                                                  std::span<const std::uint8_t> payload) {
  if (format.empty() || format.size() > kMaxFormatLength)
    throw Error("binary container: format name must have 1–255 bytes, got " + std::to_string(format.size()));
  std::vector<std::uint8_t> out;
  out.reserve(sizeof(kMagic) + 4 + format.size() + 4 + 8 + 4 + payload.size());
  append_bytes(out, kMagic, sizeof(kMagic));
  append_pod(out, static_cast<std::uint32_t>(format.size()));
  append_bytes(out, format.data(), format.size());
  append_pod(out, version);
  const std::uint64_t length = payload.size();
  append_pod(out, length);
  append_pod(out, container_crc(format, version, length, payload.data()));
  append_bytes(out, payload.data(), payload.size());
  return out;
}

namespace {
// Checks a container holding a version in [min_version, max_version]; returns the payload's offset and sets
// found_version.
std::size_t check_container(std::span<const std::uint8_t> bytes, const std::string& source, std::string_view format,
                            std::uint32_t min_version, std::uint32_t max_version, std::uint32_t& found_version) {
  auto fail = [&](const std::string& problem) { throw InputError(source, "", problem); };
  const std::size_t n = bytes.size();
  if (n < sizeof(kMagic) + 4)
    fail("truncated: " + std::to_string(n) + " bytes is too short for an mrf3d binary file header");
  if (std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) fail("not an mrf3d binary file (wrong magic)");
  std::size_t at = sizeof(kMagic);
  const auto name_length = load_pod<std::uint32_t>(bytes.data() + at);
  at += 4;
  if (name_length == 0 || name_length > kMaxFormatLength)
    fail("corrupt header: format name length " + std::to_string(name_length));
  const std::size_t header_size = at + name_length + 4 + 8 + 4;
  if (n < header_size) fail("truncated: " + std::to_string(n) + " bytes is too short for the header");
  const std::string_view found(reinterpret_cast<const char*>(bytes.data() + at), name_length);
  at += name_length;
  if (found != format) fail("file holds format '" + std::string(found) + "', expected '" + std::string(format) + "'");
  const auto version = load_pod<std::uint32_t>(bytes.data() + at);
  at += 4;
  if (version < min_version || version > max_version)
    fail("format '" + std::string(format) + "' version " + std::to_string(version) + " is not supported (this " +
         "build reads version " +
         (min_version == max_version ? std::to_string(max_version)
                                     : std::to_string(min_version) + " to " + std::to_string(max_version)) +
         ")");
  found_version = version;
  const auto length = load_pod<std::uint64_t>(bytes.data() + at);
  at += 8;
  const auto stored_crc = load_pod<std::uint32_t>(bytes.data() + at);
  at += 4;
  const std::size_t available = n - at;
  if (length > available)
    fail("truncated: header announces a " + std::to_string(length) + "-byte payload, only " +
         std::to_string(available) + " bytes follow");
  if (length < available)
    fail(std::to_string(available - length) + " unexpected bytes after the " + std::to_string(length) +
         "-byte payload");
  const std::uint32_t crc = container_crc(format, version, length, bytes.data() + at);
  if (crc != stored_crc) fail("checksum mismatch (file is corrupted)");
  return at;
}
}  // namespace

BinaryReader decode_binary_container(std::span<const std::uint8_t> bytes, std::string source, std::string_view format,
                                     std::uint32_t version) {
  std::uint32_t found_version = 0;
  const std::size_t at = check_container(bytes, source, format, version, version, found_version);
  return BinaryReader(bytes.subspan(at), std::move(source));
}

void write_binary_file(const std::filesystem::path& path, std::string_view format, std::uint32_t version,
                       const BinaryWriter& payload) {
  const std::vector<std::uint8_t> bytes = encode_binary_container(format, version, payload.bytes());
  write_file_atomically(path, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error(path.string() + ": cannot open for writing");
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) throw Error(path.string() + ": write failed");
  });
}

BinaryReader read_binary_file(const std::filesystem::path& path, std::string_view format, std::uint32_t version) {
  std::uint32_t found_version = 0;
  return read_binary_file(path, format, version, version, found_version);
}

BinaryReader read_binary_file(const std::filesystem::path& path, std::string_view format, std::uint32_t min_version,
                              std::uint32_t max_version, std::uint32_t& found_version) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), "", "cannot open file");
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size < 0) throw InputError(path.string(), "", "cannot determine the file size");
  in.seekg(0, std::ios::beg);
  BinaryReader reader(static_cast<std::size_t>(size), path.string(), [&](std::span<std::uint8_t> bytes) {
    in.read(reinterpret_cast<char*>(bytes.data()), size);
    if (!in) throw InputError(path.string(), "", "read failed");
  });
  const std::span<const std::uint8_t> bytes(reader.payload_, reader.size_);
  const std::size_t at = check_container(bytes, path.string(), format, min_version, max_version, found_version);
  reader.payload_ += at;  // the payload is the bytes after the header, in place
  reader.size_ -= at;
  return reader;
}

}  // namespace mrf3d
