#pragma once
// Internal helpers shared by the io parsers: whole-file reading, extension lookup, fast whitespace tokenising
// with line tracking, std::from_chars number parsing and byte-order aware loads. Not part of the public API.
#include <charconv>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <string_view>
#include <system_error>
#include <type_traits>

namespace mrf3d::io_detail {

// The whole file as bytes; throws mrf3d::InputError (source = path) if it cannot be opened or read.
std::string read_file_bytes(const std::filesystem::path& path);

// Writes bytes to path atomically (mrf3d::write_file_atomically); throws mrf3d::Error on a failed write.
void write_file_bytes(const std::filesystem::path& path, std::string_view bytes);

// Lower-case extension without the dot ("PLY" -> "ply"); empty if none.
std::string lower_extension(const std::filesystem::path& path);

// A token for an error message: at most 32 characters, non-printable bytes as '?', in quotes.
std::string quote_token(std::string_view token);

inline std::string line_pos(std::size_t line) { return "line " + std::to_string(line); }
inline std::string byte_pos(std::size_t byte) { return "byte " + std::to_string(byte); }

inline bool is_space(char c) noexcept { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

// Parses the whole token as a number (a leading '+' is allowed); false if it is not one, or out of range.
template <class T>
inline bool parse_number(std::string_view tok, T& out) noexcept {
  if (!tok.empty() && tok.front() == '+') tok.remove_prefix(1);
  if (tok.empty()) return false;
  const char* end = tok.data() + tok.size();
  std::from_chars_result r;
  if constexpr (std::is_floating_point_v<T>)
    r = std::from_chars(tok.data(), end, out, std::chars_format::general);
  else
    r = std::from_chars(tok.data(), end, out);
  return r.ec == std::errc() && r.ptr == end;
}

// Splits one line into whitespace-separated tokens.
class LineTokens {
 public:
  explicit LineTokens(std::string_view line) noexcept : s_(line) {}
  // Next token, or false at the end of the line.
  bool next(std::string_view& tok) noexcept {
    while (pos_ < s_.size() && is_space(s_[pos_])) ++pos_;
    if (pos_ >= s_.size()) return false;
    const std::size_t b = pos_;
    while (pos_ < s_.size() && !is_space(s_[pos_])) ++pos_;
    tok = s_.substr(b, pos_ - b);
    return true;
  }
  // The rest of the line after the tokens read so far, leading blanks removed.
  std::string_view rest() noexcept {
    while (pos_ < s_.size() && is_space(s_[pos_])) ++pos_;
    return s_.substr(pos_);
  }

 private:
  std::string_view s_;   // the line
  std::size_t pos_ = 0;  // read position
};

// Splits text into lines ('\n' ends a line; a trailing '\r' is dropped), counting line numbers from first_line.
class LineScanner {
 public:
  LineScanner(std::string_view text, std::size_t first_line = 1) noexcept : s_(text), next_line_(first_line) {}
  // Next line, or false at the end of the text.
  bool next(std::string_view& line) noexcept {
    if (pos_ >= s_.size()) return false;
    const void* nl = std::memchr(s_.data() + pos_, '\n', s_.size() - pos_);
    const std::size_t e = nl ? static_cast<std::size_t>(static_cast<const char*>(nl) - s_.data()) : s_.size();
    line = s_.substr(pos_, e - pos_);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos_ = nl ? e + 1 : e;
    line_ = next_line_++;
    return true;
  }
  std::size_t line() const noexcept { return line_; }                  // number of the line last returned
  std::size_t offset() const noexcept { return pos_; }                 // byte offset just after the line last returned
  std::size_t remaining() const noexcept { return s_.size() - pos_; }  // bytes not yet returned

 private:
  std::string_view s_;         // the text
  std::size_t pos_ = 0;        // start of the next line
  std::size_t line_ = 0;       // number of the line last returned
  std::size_t next_line_ = 1;  // number of the next line
};

// Whitespace-separated tokens across lines, with the line number of the last token.
class TokenStream {
 public:
  TokenStream(std::string_view text, std::size_t first_line = 1) noexcept : s_(text), line_(first_line) {}
  // Next token, or false at the end of the text.
  bool next(std::string_view& tok) noexcept {
    while (pos_ < s_.size() && (is_space(s_[pos_]) || s_[pos_] == '\n')) {
      if (s_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= s_.size()) return false;
    const std::size_t b = pos_;
    while (pos_ < s_.size() && !is_space(s_[pos_]) && s_[pos_] != '\n') ++pos_;
    tok = s_.substr(b, pos_ - b);
    return true;
  }
  std::size_t line() const noexcept { return line_; }                  // line of the last token
  std::size_t remaining() const noexcept { return s_.size() - pos_; }  // bytes not yet consumed

 private:
  std::string_view s_;    // the text
  std::size_t pos_ = 0;   // read position
  std::size_t line_ = 1;  // current line number
};

// Loads a T stored at p, swapping the byte order when swap is true.
template <class T>
inline T load(const unsigned char* p, bool swap) noexcept {
  unsigned char b[sizeof(T)];
  if (swap) {
    for (std::size_t i = 0; i < sizeof(T); ++i) b[i] = p[sizeof(T) - 1 - i];
  } else {
    std::memcpy(b, p, sizeof(T));
  }
  T v;
  std::memcpy(&v, b, sizeof(T));
  return v;
}

// Appends the shortest text that reads back as exactly v.
template <class T>
inline void append_number(std::string& out, T v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  out.append(buf, r.ptr);
}

}  // namespace mrf3d::io_detail
