// Internal helpers of the colmap library for line-oriented text files: whole-file reading,
// line and token cursors, number parsing with std::from_chars (no iostream per token, so the
// 1.89 M-point models of the paper parse in seconds), exact number formatting and a buffered
// file writer. Not part of the public API.
#pragma once

#include <charconv>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <system_error>
#include <type_traits>

#include "util/mapped_file.h"
#include "util/progress.h"
#include "util/status.h"

namespace cpfloc::colmap::internal {

// A whole file, memory-mapped; an empty file gives an empty view (MappedFile refuses size 0).
class FileContents {
 public:
  static StatusOr<FileContents> Read(const std::string& path);
  std::string_view view() const {
    if (mapping_ == nullptr) return {};
    return {reinterpret_cast<const char*>(mapping_->data()), mapping_->size()};
  }

 private:
  std::shared_ptr<MappedFile> mapping_;
};

// "path:line: message", the prefix of every text-format error.
std::string AtLine(const std::string& path, size_t line_number, const std::string& message);

// Lines of a buffer, numbered from 1; a trailing '\r' (CRLF files) is dropped.
class LineCursor {
 public:
  explicit LineCursor(std::string_view text) : text_(text) {}
  // False at the end of the buffer.
  bool Next(std::string_view* line);
  size_t line_number() const { return line_number_; }
  size_t offset() const { return offset_; }

 private:
  std::string_view text_;
  size_t offset_ = 0;
  size_t line_number_ = 0;
};

inline bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }
std::string_view Trim(std::string_view text);
// Blank lines and lines whose first non-space character is '#'.
bool IsBlankOrComment(std::string_view line);

// Whitespace-separated tokens of one line.
class TokenCursor {
 public:
  explicit TokenCursor(std::string_view line) : line_(line) {}
  bool Next(std::string_view* token);
  // The rest of the line without its surrounding spaces (image names may hold spaces).
  std::string_view Rest();
  size_t CountRemaining() const;
  // True when another token follows (skips the spaces before it).
  bool HasMore() {
    while (pos_ < line_.size() && IsSpace(line_[pos_])) ++pos_;
    return pos_ < line_.size();
  }

 private:
  std::string_view line_;
  size_t pos_ = 0;
};

// Parses the whole token; false when it is not a number of the type or out of its range.
template <typename T>
bool ParseInteger(std::string_view token, T* value) {
  static_assert(std::is_integral_v<T>);
  const char* begin = token.data();
  const char* end = token.data() + token.size();
  if (begin != end && *begin == '+') {
    ++begin;
    if (begin != end && *begin == '-') return false;  // "+-1"
  }
  const auto [ptr, ec] = std::from_chars(begin, end, *value);
  return ec == std::errc() && ptr == end && begin != end;
}
// Finite doubles only: nan and inf are rejected (they would poison every later computation).
bool ParseFiniteDouble(std::string_view token, double* value);

// Quotes a token for messages, cut to a readable length.
std::string Quote(std::string_view token);

// Reads the fields of one line in order; each getter returns false and records a Status naming
// the file, line, field and value on failure.
class FieldReader {
 public:
  FieldReader(const std::string& path, size_t line_number, std::string_view line)
      : path_(path), line_number_(line_number), tokens_(line) {}

  bool Token(const char* field, std::string_view* value) {
    if (tokens_.Next(value)) {
      ++num_read_;
      return true;
    }
    return Fail(std::string("missing ") + field + " (the line ends after " +
                std::to_string(num_read_) + " fields)");
  }
  template <typename T>
  bool Integer(const char* field, T* value) {
    std::string_view token;
    if (!Token(field, &token)) return false;
    if (ParseInteger(token, value)) return true;
    return Fail(std::string(field) + " " + Quote(token) + " is not an integer in [" +
                std::to_string(std::numeric_limits<T>::min()) + ", " +
                std::to_string(std::numeric_limits<T>::max()) + "]");
  }
  bool Double(const char* field, double* value) {
    std::string_view token;
    if (!Token(field, &token)) return false;
    if (ParseFiniteDouble(token, value)) return true;
    return Fail(std::string(field) + " " + Quote(token) + " is not a finite number");
  }
  TokenCursor& tokens() { return tokens_; }
  // Records and returns false, so callers can write `return reader.Fail(...)`.
  bool Fail(const std::string& message) {
    status_ = InvalidArgumentError(AtLine(path_, line_number_, message));
    return false;
  }
  Status Error(const std::string& message) const {
    return InvalidArgumentError(AtLine(path_, line_number_, message));
  }
  const Status& status() const { return status_; }

 private:
  const std::string& path_;
  size_t line_number_;
  TokenCursor tokens_;
  size_t num_read_ = 0;
  Status status_;
};

// Shortest text that reads back to the same double (std::to_chars), e.g. "0.1", "1e-05".
void AppendDouble(std::string* out, double value);
template <typename T>
void AppendInteger(std::string* out, T value) {
  char buffer[24];
  const auto [ptr, ec] = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out->append(buffer, ptr);
}

// Writes a file through a large in-memory buffer flushed in chunks.
class BufferedFileWriter {
 public:
  explicit BufferedFileWriter(std::string path) : path_(std::move(path)) {}
  ~BufferedFileWriter();
  BufferedFileWriter(const BufferedFileWriter&) = delete;
  BufferedFileWriter& operator=(const BufferedFileWriter&) = delete;

  Status Open();
  std::string& buffer() { return buffer_; }
  // Flushes when the buffer holds more than a few MB; call after each record.
  Status MaybeFlush() { return buffer_.size() >= (4u << 20) ? Flush() : Status::Ok(); }
  Status Flush();
  Status Close();
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::FILE* file_ = nullptr;
  std::string buffer_;
};

// Files larger than this show a progress bar while they are read or written.
inline constexpr uint64_t kProgressMinBytes = 32ull << 20;
// A progress bar over `bytes` for big files, else null.
inline std::unique_ptr<Progress> ProgressForFile(const std::string& label, uint64_t bytes) {
  if (bytes < kProgressMinBytes) return nullptr;
  return std::make_unique<Progress>(label, bytes);
}

}  // namespace cpfloc::colmap::internal
