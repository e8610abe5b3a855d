#include "util/untrusted_text.h"

#include <gtest/gtest.h>
#include <spdlog/details/log_msg.h>

#include "util/escaping_log_formatter.h"

namespace cpfloc {
namespace {

TEST(UntrustedText, ControlCharactersAreEscapedInLogText) {
  EXPECT_EQ(EscapeControlCharacters("plain name-1.2"), "plain name-1.2");
  EXPECT_EQ(EscapeControlCharacters("a\nb\rc\td"), "a\\nb\\rc\\td");
  EXPECT_EQ(EscapeControlCharacters("red \x1b[31m!"), "red \\x1b[31m!");
  EXPECT_EQ(EscapeControlCharacters(std::string("nul\0x", 5)), "nul\\x00x");
  EXPECT_EQ(EscapeControlCharacters("del\x7f"), "del\\x7f");
  // UTF-8 stays readable; the C1 control U+009B (a CSI for some terminals) does not.
  EXPECT_EQ(EscapeControlCharacters("caf\xc3\xa9"), "caf\xc3\xa9");
  EXPECT_EQ(EscapeControlCharacters("x\xc2\x9b" "2J"), "x\\u009b2J");
}

TEST(UntrustedText, EchoedClientStringsAreCutAndEscaped) {
  EXPECT_EQ(EchoUntrusted("castle"), "castle");
  EXPECT_EQ(EchoUntrusted("it's a\\b\n"), "it\\'s a\\\\b\\n");
  EXPECT_EQ(EchoUntrusted("caf\xc3\xa9"), "caf\\xc3\\xa9");
  const std::string huge(1 << 20, 'v');
  const std::string echoed = EchoUntrusted(huge);
  EXPECT_EQ(echoed, std::string(kMaxEchoedChars, 'v') + " ... (1048576 bytes)");
  EXPECT_EQ(EchoUntrusted("abcdef", 3), "abc ... (6 bytes)");
}

TEST(UntrustedText, TheLogFormatterEscapesEveryMessage) {
  EscapingLogFormatter formatter;
  const std::string payload = "request id=x\n[2024-01-01 00:00:00.000] [info] forged \x1b[2J";
  spdlog::details::log_msg msg("server", spdlog::level::info,
                               spdlog::string_view_t(payload.data(), payload.size()));
  spdlog::memory_buf_t out;
  formatter.format(msg, out);
  const std::string line(out.data(), out.size());
  // One line (the final newline is the formatter's own), no escape byte left.
  EXPECT_EQ(line.find('\n'), line.size() - 1) << line;
  EXPECT_EQ(line.find('\x1b'), std::string::npos) << line;
  EXPECT_NE(line.find("id=x\\n[2024-01-01 00:00:00.000] [info] forged \\x1b[2J"), std::string::npos) << line;
}

}  // namespace
}  // namespace cpfloc
