// Text that came from outside the server (a client's request, a folder name on disk) made safe
// to put into an error message or a log line: it cannot start a new log line, move a
// terminal's cursor or colour its output, and a client cannot make a message arbitrarily long.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace cpfloc {

// Names, versions and request ids are at most this long; longer client strings are cut to it
// when echoed.
inline constexpr size_t kMaxEchoedChars = 128;

// Log lines: every ASCII control character (bytes < 0x20 and 0x7f) and every C1 control
// character (UTF-8 U+0080..U+009F) as an escape (\n, \r, \t, \x1b, \u009b); other bytes as
// they are, so UTF-8 names stay readable.
std::string EscapeControlCharacters(std::string_view text);

// A client's string inside a message: at most `max_chars` of its bytes, with control
// characters, non-ASCII bytes, the quote and the backslash escaped (\n, \x1b, \xc3, \', \\),
// and " ... (N bytes)" appended when it was cut. Callers put it between single quotes.
std::string EchoUntrusted(std::string_view text, size_t max_chars = kMaxEchoedChars);

}  // namespace cpfloc
