#include "server/model_spec.h"

#include <algorithm>

#include "util/untrusted_text.h"

namespace cpfloc::server {
namespace {

bool IsNameCharacter(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
         c == '.' || c == '-';
}

bool IsLabel(const std::string& text) {
  return !text.empty() && text.size() <= kMaxEchoedChars &&
         std::all_of(text.begin(), text.end(), IsNameCharacter);
}

Status CheckLabel(const std::string& field, const std::string& value) {
  if (IsLabel(value)) return Status::Ok();
  return InvalidArgumentError(field + " '" + EchoUntrusted(value) + "' (" +
                              std::to_string(value.size()) + " bytes) must be 1-" +
                              std::to_string(kMaxEchoedChars) + " characters of [A-Za-z0-9_.-]");
}

}  // namespace

bool IsValidModelName(const std::string& name) { return IsLabel(name); }
bool IsValidVersionLabel(const std::string& version) { return IsLabel(version); }

Status CheckModelName(const std::string& field, const std::string& name) {
  return CheckLabel(field, name);
}

Status CheckVersionLabel(const std::string& field, const std::string& version) {
  return CheckLabel(field, version);
}

Status CheckRequestId(const std::string& request_id) {
  const bool visible = std::all_of(request_id.begin(), request_id.end(),
                                   [](char c) { return c > 0x20 && c < 0x7f; });
  if (visible && request_id.size() <= kMaxEchoedChars) return Status::Ok();
  return InvalidArgumentError("request_id '" + EchoUntrusted(request_id) + "' (" +
                              std::to_string(request_id.size()) + " bytes) must be at most " +
                              std::to_string(kMaxEchoedChars) +
                              " visible ASCII characters (no spaces or control characters)");
}

}  // namespace cpfloc::server
