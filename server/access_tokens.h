// The tokens file (auth.tokens_file, metrics.token_file): one line per client,
//
//   NAME ROLE sha256:HEX      # e.g.  fleet-7 localize sha256:9f86d08...
//
// NAME names the client in logs and per-client limits ([A-Za-z0-9_.-], 1-128 characters), ROLE
// is what it may do, HEX the SHA-256 of its token (64 hex digits): the tokens themselves are
// never stored on the server. Blank lines and lines starting with '#' are ignored.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "util/status.h"

namespace cpfloc::server {

// kAdmin may do everything kLocalize may; kMetrics may only scrape /metrics.
enum class Role { kLocalize, kAdmin, kMetrics };
const char* RoleName(Role role);
// "localize", "admin", "metrics"; InvalidArgument naming `field` otherwise.
StatusOr<Role> ParseRole(const std::string& field, const std::string& text);
// Whether a caller of role `held` may do what needs role `needed`.
bool RoleAllows(Role held, Role needed);

using Sha256Digest = std::array<uint8_t, 32>;
Sha256Digest Sha256(std::string_view bytes);

struct AccessToken {
  std::string name;
  Role role = Role::kLocalize;
  Sha256Digest token_sha256{};
};

class AccessTokens {
 public:
  AccessTokens() = default;
  // Reads the file; `setting` (e.g. "auth.tokens_file") names it in errors. Refuses a file that
  // other users may write (they could make themselves admin).
  static StatusOr<AccessTokens> Load(const std::string& setting, const std::string& path);
  // InvalidArgument naming `origin` and the line for a malformed line, an unknown role, a
  // name or a token hash given twice.
  static StatusOr<AccessTokens> Parse(const std::string& text, const std::string& origin);

  // The entry whose hash is SHA-256(token), or null. Every entry's hash is compared in constant
  // time, whichever matches, so the time taken says nothing about the stored hashes.
  const AccessToken* Find(std::string_view token) const;
  size_t size() const { return tokens_.size(); }
  bool empty() const { return tokens_.empty(); }

 private:
  std::vector<AccessToken> tokens_;
};

}  // namespace cpfloc::server
