#pragma once
// A versioned, checksummed binary container for every mrf3d model / index file (trees, forests, …).
//
// Layout (little-endian):
//   bytes 0–7    magic "MRF3DBIN"
//   u32          length L of the format name (1–255)
//   L bytes      format name, e.g. "mrf3d.forest"
//   u32          format version
//   u64          payload length P
//   u32          CRC-32 (zlib) of the format name, version, payload length and payload
//   P bytes      payload, written and read with BinaryWriter / BinaryReader
// A reader asks for one format name and one version; anything else (truncated file, wrong magic, other format,
// other version, bad checksum, trailing bytes) is an mrf3d::InputError naming the file and the problem.
#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace mrf3d {

static_assert(std::endian::native == std::endian::little, "mrf3d binary files assume a little-endian host");

// Builds a payload in memory: PODs, flat arrays (u64 count + elements) and strings (u64 length + bytes).
class BinaryWriter {
 public:
  // Appends `size` raw bytes.
  void write_bytes(const void* data, std::size_t size);

  // Appends one trivially copyable value, as its in-memory bytes.
  template <class T>
  void write_pod(const T& value) {
    static_assert(std::is_trivially_copyable_v<T>);
    write_bytes(&value, sizeof(T));
  }

  // Appends a flat array: its element count as u64, then the elements.
  template <class T>
  void write_vector(std::span<const T> values) {
    static_assert(std::is_trivially_copyable_v<T>);
    write_pod<std::uint64_t>(values.size());
    write_bytes(values.data(), values.size_bytes());
  }

  // Appends a string: its length as u64, then its bytes.
  void write_string(std::string_view s);

  const std::vector<std::uint8_t>& bytes() const noexcept { return bytes_; }

 private:
  std::vector<std::uint8_t> bytes_;  // the payload so far
};

// Reads a payload back with bounds checks. Every failure is an InputError(source, "payload byte N", problem).
class BinaryReader {
 public:
  // payload: the bytes to read (copied); source: the file name (or other origin) used in error messages.
  BinaryReader(std::span<const std::uint8_t> payload, std::string source);
  // A payload of `size` bytes that `fill` writes in place (e.g. a decompressor), never zero-filled first: a
  // retrieval index's 440 MB of trees cost a second pass over memory otherwise. fill may throw.
  BinaryReader(std::size_t size, std::string source, const std::function<void(std::span<std::uint8_t>)>& fill);

  // Copies the next `size` bytes into out; throws if fewer remain.
  void read_bytes(void* out, std::size_t size);

  // Reads one trivially copyable value.
  template <class T>
  T read_pod() {
    static_assert(std::is_trivially_copyable_v<T>);
    T value;
    read_bytes(&value, sizeof(T));
    return value;
  }

  // Reads a flat array written by BinaryWriter::write_vector. Throws if the stored count runs past the payload's
  // end, or if expected_count >= 0 and the count differs (what names the array in that message).
  template <class T>
  std::vector<T> read_vector(std::int64_t expected_count = -1, std::string_view what = "array") {
    static_assert(std::is_trivially_copyable_v<T>);
    const std::size_t at = position_;
    const std::uint64_t count = read_pod<std::uint64_t>();
    check_count(at, count, sizeof(T), expected_count, what);
    std::vector<T> values(static_cast<std::size_t>(count));
    read_bytes(values.data(), values.size() * sizeof(T));
    return values;
  }

  // Reads a flat array of exactly `count` elements straight into out (count elements of storage).
  template <class T>
  void read_array(T* out, std::size_t count, std::string_view what = "array") {
    static_assert(std::is_trivially_copyable_v<T>);
    const std::size_t at = position_;
    const std::uint64_t stored = read_pod<std::uint64_t>();
    check_count(at, stored, sizeof(T), static_cast<std::int64_t>(count), what);
    read_bytes(out, count * sizeof(T));
  }

  // A view of the next flat byte array (BinaryWriter::write_vector<std::uint8_t>), without a copy; it stays valid
  // while the reader lives. Throws if the stored count runs past the payload's end.
  std::span<const std::uint8_t> view_byte_vector(std::string_view what = "array");

  // Reads a string written by BinaryWriter::write_string.
  std::string read_string();

  // Throws unless every payload byte has been read.
  void expect_end() const;

  // Throws InputError(source, position, problem); for the callers' own semantic checks.
  [[noreturn]] void fail(const std::string& position, const std::string& problem) const;

  std::size_t position() const noexcept { return position_; }           // next byte to read
  std::size_t remaining() const noexcept { return size_ - position_; }  // bytes left
  const std::string& source() const noexcept { return source_; }

 private:
  void check_count(std::size_t at, std::uint64_t count, std::size_t element_size, std::int64_t expected_count,
                   std::string_view what) const;
  friend BinaryReader read_binary_file(const std::filesystem::path&, std::string_view, std::uint32_t, std::uint32_t,
                                       std::uint32_t&);
  std::unique_ptr<std::uint8_t[]> storage_;  // the bytes held (a file's also hold its container header)
  const std::uint8_t* payload_ = nullptr;    // the payload's first byte, inside storage_
  std::size_t size_ = 0;                     // payload bytes
  std::string source_;                       // file name for error messages
  std::size_t position_ = 0;                 // read cursor
};

// Wraps a payload in the container header (magic, format name, version, length, CRC-32).
// Throws mrf3d::Error if the format name is empty or longer than 255 bytes.
std::vector<std::uint8_t> encode_binary_container(std::string_view format, std::uint32_t version,
                                                  std::span<const std::uint8_t> payload);

// Checks a container and returns a reader over its payload. source names the bytes' origin in errors.
// Throws InputError(source, "", problem) on a short buffer, wrong magic, other format or version, a payload
// length that disagrees with the buffer, or a checksum mismatch.
BinaryReader decode_binary_container(std::span<const std::uint8_t> bytes, std::string source, std::string_view format,
                                     std::uint32_t version);

// Writes a container file atomically (temporary + rename). Throws mrf3d::Error if it cannot be written.
void write_binary_file(const std::filesystem::path& path, std::string_view format, std::uint32_t version,
                       const BinaryWriter& payload);

// Reads and checks a container file (see decode_binary_container); errors name the file.
// Throws InputError if the file cannot be opened.
BinaryReader read_binary_file(const std::filesystem::path& path, std::string_view format, std::uint32_t version);

// The same for a format read in several versions: accepts min_version..max_version and sets found_version to the
// file's, so the caller can read an older payload layout.
BinaryReader read_binary_file(const std::filesystem::path& path, std::string_view format, std::uint32_t min_version,
                              std::uint32_t max_version, std::uint32_t& found_version);

}  // namespace mrf3d
