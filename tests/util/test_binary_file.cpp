#include <gtest/gtest.h>

#include <array>
#include <cstring>
#include <fstream>
#include <iterator>

#include "mrf3d/util/binary_file.h"
#include "mrf3d/util/error.h"
#include "test_data.h"

using namespace mrf3d;
namespace fs = std::filesystem;

namespace {
struct Pod {
  std::int32_t a;  // some int
  float b;         // some float
};

BinaryWriter sample_payload() {
  BinaryWriter w;
  w.write_pod<std::uint32_t>(0xdeadbeefu);
  w.write_pod(Pod{-7, 2.5f});
  const std::vector<float> v = {1.0f, -2.0f, 3.5f};
  w.write_vector<float>(v);
  w.write_string("hello");
  w.write_vector<std::int64_t>(std::vector<std::int64_t>{});
  return w;
}

std::vector<std::uint8_t> slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
void spit(const fs::path& p, const std::vector<std::uint8_t>& bytes) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

// Expects read_binary_file to throw an InputError naming the file whose problem contains `needle`.
void expect_input_error(const fs::path& p, std::string_view format, std::uint32_t version, const std::string& needle) {
  try {
    read_binary_file(p, format, version);
    FAIL() << "no error for " << needle;
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), p.string());
    EXPECT_NE(e.problem().find(needle), std::string::npos) << e.what();
  }
}
}  // namespace

TEST(BinaryFile, RoundTrip) {
  const fs::path dir = test::fresh_temp_dir("binary_roundtrip");
  const fs::path p = dir / "x.bin";
  write_binary_file(p, "mrf3d.test", 3, sample_payload());
  BinaryReader r = read_binary_file(p, "mrf3d.test", 3);
  EXPECT_EQ(r.source(), p.string());
  EXPECT_EQ(r.read_pod<std::uint32_t>(), 0xdeadbeefu);
  const Pod pod = r.read_pod<Pod>();
  EXPECT_EQ(pod.a, -7);
  EXPECT_EQ(pod.b, 2.5f);
  EXPECT_EQ(r.read_vector<float>(3), (std::vector<float>{1.0f, -2.0f, 3.5f}));
  EXPECT_EQ(r.read_string(), "hello");
  EXPECT_TRUE(r.read_vector<std::int64_t>().empty());
  EXPECT_EQ(r.remaining(), 0u);
  EXPECT_NO_THROW(r.expect_end());
  EXPECT_THROW(r.read_pod<std::uint8_t>(), InputError);
  fs::remove_all(dir);
}

TEST(BinaryFile, ReaderBoundsAndCounts) {
  BinaryWriter w;
  w.write_vector<float>(std::vector<float>{1, 2});
  w.write_pod<std::uint64_t>(1000000);  // a count with no elements behind it
  BinaryReader r(w.bytes(), "mem");
  EXPECT_THROW(r.read_vector<float>(5, "weights"), InputError);  // wrong expected count
  BinaryReader r2(w.bytes(), "mem");
  EXPECT_EQ(r2.read_vector<float>().size(), 2u);
  try {
    r2.read_vector<float>();
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), "mem");
    EXPECT_NE(e.problem().find("runs past the end"), std::string::npos) << e.what();
  }
  BinaryReader r3(w.bytes(), "mem");
  r3.read_vector<float>();
  EXPECT_THROW(r3.expect_end(), InputError);
}

TEST(BinaryFile, RejectsDamagedFiles) {
  const fs::path dir = test::fresh_temp_dir("binary_damaged");
  const fs::path good = dir / "good.bin";
  write_binary_file(good, "mrf3d.test", 1, sample_payload());
  const std::vector<std::uint8_t> bytes = slurp(good);
  ASSERT_GT(bytes.size(), 40u);
  const fs::path bad = dir / "bad.bin";

  expect_input_error(good, "mrf3d.test", 2, "version 1");  // another version
  expect_input_error(good, "mrf3d.other", 1, "format");    // another format
  expect_input_error(dir / "missing.bin", "mrf3d.test", 1, "cannot open");

  for (std::size_t cut : {std::size_t{0}, std::size_t{5}, std::size_t{20}, bytes.size() - 1}) {
    spit(bad, std::vector<std::uint8_t>(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(cut)));
    expect_input_error(bad, "mrf3d.test", 1, "truncated");
  }
  std::vector<std::uint8_t> b = bytes;
  b[0] = 'X';
  spit(bad, b);
  expect_input_error(bad, "mrf3d.test", 1, "magic");

  b = bytes;
  b.back() ^= 0x01;  // flip one payload bit
  spit(bad, b);
  expect_input_error(bad, "mrf3d.test", 1, "checksum");

  b = bytes;
  b.push_back(0);
  spit(bad, b);
  expect_input_error(bad, "mrf3d.test", 1, "unexpected bytes");
  fs::remove_all(dir);
}

TEST(BinaryFile, InMemoryContainer) {
  const BinaryWriter w = sample_payload();
  const std::vector<std::uint8_t> c = encode_binary_container("mrf3d.test", 9, w.bytes());
  BinaryReader r = decode_binary_container(c, "buffer", "mrf3d.test", 9);
  EXPECT_EQ(r.remaining(), w.bytes().size());
  EXPECT_THROW(encode_binary_container("", 1, w.bytes()), Error);
  EXPECT_THROW(decode_binary_container(std::span(c).first(10), "buffer", "mrf3d.test", 9), InputError);
}

namespace {
// Reference CRC-32 (IEEE 802.3, reflected, as zlib's crc32), byte by byte from its table.
std::uint32_t reference_crc32(std::uint32_t crc, const std::uint8_t* data, std::size_t size) {
  static const auto table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  crc = ~crc;
  for (std::size_t i = 0; i < size; ++i) crc = table[(crc ^ data[i]) & 0xFFu] ^ (crc >> 8);
  return ~crc;
}
}  // namespace

// A payload over 32 MB is checksummed in parallel chunks joined by crc32_combine: the stored CRC must be the plain
// serial CRC of the header fields and payload, and damage inside any chunk must be caught.
TEST(BinaryFile, LargePayloadChecksumIsTheSerialCrc) {
  std::vector<std::uint8_t> payload((std::size_t{40} << 20) + 12345);
  std::uint64_t state = 0x9E3779B97F4A7C15ull;
  for (auto& b : payload) {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    b = static_cast<std::uint8_t>(state >> 56);
  }
  const std::string format = "mrf3d.test";
  const std::uint32_t version = 4;
  const std::vector<std::uint8_t> c = encode_binary_container(format, version, payload);
  const std::size_t header = 8 + 4 + format.size() + 4 + 8;  // magic, name length, name, version, length
  ASSERT_EQ(c.size(), header + 4 + payload.size());
  std::uint32_t stored = 0;
  std::memcpy(&stored, c.data() + header, 4);
  // The CRC covers the header from the name length on (not the magic), then the payload.
  std::uint32_t crc = reference_crc32(0, c.data() + 8, header - 8);
  crc = reference_crc32(crc, payload.data(), payload.size());
  EXPECT_EQ(stored, crc);
  EXPECT_EQ(decode_binary_container(c, "buffer", format, version).remaining(), payload.size());
  for (const std::size_t at : {std::size_t{0}, std::size_t{17} << 20, payload.size() - 1}) {
    std::vector<std::uint8_t> bad = c;
    bad[header + 4 + at] ^= 0x10;
    EXPECT_THROW(decode_binary_container(bad, "buffer", format, version), InputError) << "byte " << at;
  }
}
