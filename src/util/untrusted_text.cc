#include "util/untrusted_text.h"

namespace cpfloc {
namespace {

constexpr char kHex[] = "0123456789abcdef";

void AppendHexEscape(unsigned char c, std::string* out) {
  out->append("\\x");
  out->push_back(kHex[c >> 4]);
  out->push_back(kHex[c & 0xf]);
}

// \n, \r, \t for the common ones, \xNN for the others.
void AppendControlEscape(unsigned char c, std::string* out) {
  switch (c) {
    case '\n': out->append("\\n"); break;
    case '\r': out->append("\\r"); break;
    case '\t': out->append("\\t"); break;
    default: AppendHexEscape(c, out);
  }
}

bool IsAsciiControl(unsigned char c) { return c < 0x20 || c == 0x7f; }

}  // namespace

std::string EscapeControlCharacters(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (size_t i = 0; i < text.size(); ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (IsAsciiControl(c)) {
      AppendControlEscape(c, &out);
    } else if (c == 0xc2 && i + 1 < text.size() && static_cast<unsigned char>(text[i + 1]) >= 0x80 &&
               static_cast<unsigned char>(text[i + 1]) <= 0x9f) {
      // A C1 control character (e.g. U+009B, which some terminals read as CSI).
      const auto low = static_cast<unsigned char>(text[++i]);
      out.append("\\u00");
      out.push_back(kHex[low >> 4]);
      out.push_back(kHex[low & 0xf]);
    } else {
      out.push_back(static_cast<char>(c));
    }
  }
  return out;
}

std::string EchoUntrusted(std::string_view text, size_t max_chars) {
  const std::string_view kept = text.substr(0, max_chars);
  std::string out;
  out.reserve(kept.size() + 16);
  for (const char ch : kept) {
    const auto c = static_cast<unsigned char>(ch);
    if (IsAsciiControl(c)) {
      AppendControlEscape(c, &out);
    } else if (c >= 0x80) {
      AppendHexEscape(c, &out);
    } else if (c == '\'' || c == '\\') {
      out.push_back('\\');
      out.push_back(ch);
    } else {
      out.push_back(ch);
    }
  }
  if (kept.size() < text.size()) out += " ... (" + std::to_string(text.size()) + " bytes)";
  return out;
}

}  // namespace cpfloc
