// spdlog's pattern formatter with the message's control characters escaped
// (util/untrusted_text.h), so that no string reaching a log line -- a client's request id, a
// model name, a folder name -- can forge a line or send a terminal escape sequence. Installed
// once by the server for every logger; call sites need not remember to escape.
#pragma once

#include <spdlog/formatter.h>
#include <spdlog/pattern_formatter.h>

#include <memory>

namespace cpfloc {

class EscapingLogFormatter final : public spdlog::formatter {
 public:
  EscapingLogFormatter();
  void format(const spdlog::details::log_msg& msg, spdlog::memory_buf_t& dest) override;
  std::unique_ptr<spdlog::formatter> clone() const override;

 private:
  std::unique_ptr<spdlog::pattern_formatter> pattern_;  // spdlog's default pattern
};

// Makes every registered logger (and the default one) use EscapingLogFormatter.
void EscapeControlCharactersInLogs();

}  // namespace cpfloc
