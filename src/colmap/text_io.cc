#include "colmap/text_io.h"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>

namespace cpfloc::colmap::internal {

StatusOr<FileContents> FileContents::Read(const std::string& path) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status)) {
    return NotFoundError("file '" + path + "' does not exist");
  }
  if (!std::filesystem::is_regular_file(status)) {
    return FailedPreconditionError("'" + path + "' is not a regular file");
  }
  FileContents contents;
  if (std::filesystem::file_size(path, ec) == 0 && !ec) return contents;
  auto mapping = MappedFile::Open(path);
  if (!mapping.ok()) return mapping.status();
  contents.mapping_ = std::move(mapping).value();
  return contents;
}

std::string AtLine(const std::string& path, size_t line_number, const std::string& message) {
  return path + ":" + std::to_string(line_number) + ": " + message;
}

bool LineCursor::Next(std::string_view* line) {
  if (offset_ >= text_.size()) return false;
  const size_t newline = text_.find('\n', offset_);
  const size_t end = newline == std::string_view::npos ? text_.size() : newline;
  std::string_view result = text_.substr(offset_, end - offset_);
  if (!result.empty() && result.back() == '\r') result.remove_suffix(1);
  offset_ = newline == std::string_view::npos ? text_.size() : newline + 1;
  ++line_number_;
  *line = result;
  return true;
}

std::string_view Trim(std::string_view text) {
  size_t begin = 0;
  size_t end = text.size();
  while (begin < end && IsSpace(text[begin])) ++begin;
  while (end > begin && IsSpace(text[end - 1])) --end;
  return text.substr(begin, end - begin);
}

bool IsBlankOrComment(std::string_view line) {
  const std::string_view trimmed = Trim(line);
  return trimmed.empty() || trimmed.front() == '#';
}

bool TokenCursor::Next(std::string_view* token) {
  while (pos_ < line_.size() && IsSpace(line_[pos_])) ++pos_;
  if (pos_ >= line_.size()) return false;
  const size_t begin = pos_;
  while (pos_ < line_.size() && !IsSpace(line_[pos_])) ++pos_;
  *token = line_.substr(begin, pos_ - begin);
  return true;
}

std::string_view TokenCursor::Rest() {
  const std::string_view rest = Trim(line_.substr(pos_));
  pos_ = line_.size();
  return rest;
}

size_t TokenCursor::CountRemaining() const {
  size_t count = 0;
  size_t pos = pos_;
  while (true) {
    while (pos < line_.size() && IsSpace(line_[pos])) ++pos;
    if (pos >= line_.size()) return count;
    ++count;
    while (pos < line_.size() && !IsSpace(line_[pos])) ++pos;
  }
}

bool ParseFiniteDouble(std::string_view token, double* value) {
  const char* begin = token.data();
  const char* end = token.data() + token.size();
  if (begin != end && *begin == '+') {
    ++begin;
    if (begin != end && *begin == '-') return false;  // "+-1"
  }
  if (begin == end) return false;
  const auto [ptr, ec] = std::from_chars(begin, end, *value, std::chars_format::general);
  return ec == std::errc() && ptr == end && std::isfinite(*value);
}

void AppendDouble(std::string* out, double value) {
  char buffer[32];
  const auto [ptr, ec] = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out->append(buffer, ptr);
}

std::string Quote(std::string_view token) {
  constexpr size_t kMax = 40;
  std::string quoted(1, '\'');
  quoted.append(token.substr(0, kMax));
  if (token.size() > kMax) quoted.append("...");
  quoted.push_back('\'');
  return quoted;
}

BufferedFileWriter::~BufferedFileWriter() {
  if (file_ != nullptr) std::fclose(file_);
}

Status BufferedFileWriter::Open() {
  file_ = std::fopen(path_.c_str(), "wb");
  if (file_ == nullptr) {
    return FailedPreconditionError("cannot create '" + path_ + "': " + std::strerror(errno));
  }
  buffer_.reserve(5u << 20);
  return Status::Ok();
}

Status BufferedFileWriter::Flush() {
  if (file_ == nullptr) return FailedPreconditionError("'" + path_ + "' is not open for writing");
  if (!buffer_.empty() && std::fwrite(buffer_.data(), 1, buffer_.size(), file_) != buffer_.size()) {
    return DataLossError("cannot write to '" + path_ + "': " + std::strerror(errno));
  }
  buffer_.clear();
  return Status::Ok();
}

Status BufferedFileWriter::Close() {
  CPFLOC_RETURN_IF_ERROR(Flush());
  const int result = std::fclose(file_);
  file_ = nullptr;
  if (result != 0) {
    return DataLossError("cannot finish writing '" + path_ + "': " + std::strerror(errno));
  }
  return Status::Ok();
}

}  // namespace cpfloc::colmap::internal
