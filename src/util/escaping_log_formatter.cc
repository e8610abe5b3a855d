#include "util/escaping_log_formatter.h"

#include <spdlog/spdlog.h>

#include <string>

#include "util/untrusted_text.h"

namespace cpfloc {

EscapingLogFormatter::EscapingLogFormatter()
    : pattern_(std::make_unique<spdlog::pattern_formatter>()) {}

void EscapingLogFormatter::format(const spdlog::details::log_msg& msg, spdlog::memory_buf_t& dest) {
  const std::string escaped =
      EscapeControlCharacters(std::string_view(msg.payload.data(), msg.payload.size()));
  spdlog::details::log_msg copy = msg;
  copy.payload = spdlog::string_view_t(escaped.data(), escaped.size());
  pattern_->format(copy, dest);
}

std::unique_ptr<spdlog::formatter> EscapingLogFormatter::clone() const {
  return std::make_unique<EscapingLogFormatter>();
}

void EscapeControlCharactersInLogs() { spdlog::set_formatter(std::make_unique<EscapingLogFormatter>()); }

}  // namespace cpfloc
