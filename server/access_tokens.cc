#include "server/access_tokens.h"

#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <sys/stat.h>
#include <unistd.h>

#include <set>
#include <sstream>

#include "server/model_spec.h"
#include "util/read_only_file.h"

namespace cpfloc::server {
namespace {

constexpr std::string_view kHashPrefix = "sha256:";

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

bool ParseDigest(std::string_view text, Sha256Digest* digest) {
  if (text.substr(0, kHashPrefix.size()) != kHashPrefix) return false;
  text.remove_prefix(kHashPrefix.size());
  if (text.size() != 2 * digest->size()) return false;
  for (size_t i = 0; i < digest->size(); ++i) {
    const int high = HexValue(text[2 * i]), low = HexValue(text[2 * i + 1]);
    if (high < 0 || low < 0) return false;
    (*digest)[i] = static_cast<uint8_t>(high << 4 | low);
  }
  return true;
}

}  // namespace

const char* RoleName(Role role) {
  switch (role) {
    case Role::kLocalize: return "localize";
    case Role::kAdmin: return "admin";
    case Role::kMetrics: return "metrics";
  }
  return "unknown";
}

StatusOr<Role> ParseRole(const std::string& field, const std::string& text) {
  for (Role role : {Role::kLocalize, Role::kAdmin, Role::kMetrics}) {
    if (text == RoleName(role)) return role;
  }
  return InvalidArgumentError(field + " is '" + text + "'; expected localize, admin or metrics");
}

bool RoleAllows(Role held, Role needed) {
  return held == needed || (held == Role::kAdmin && needed == Role::kLocalize);
}

Sha256Digest Sha256(std::string_view bytes) {
  Sha256Digest digest{};
  unsigned int size = 0;
  EVP_Digest(bytes.data(), bytes.size(), digest.data(), &size, EVP_sha256(), nullptr);
  return digest;
}

StatusOr<AccessTokens> AccessTokens::Load(const std::string& setting, const std::string& path) {
  CPFLOC_ASSIGN_OR_RETURN(ReadOnlyFile file, ReadOnlyFile::Open(path, path));
  const std::string where = setting + " '" + path + "'";
  if (!file.is_regular()) return FailedPreconditionError(where + " is " + file.kind());
  struct stat st {};
  if (::fstat(file.fd(), &st) == 0 && (st.st_mode & S_IWOTH) != 0) {
    return PermissionDeniedError(where + " may be written by any user, who could give themselves "
                                 "any role; chmod o-w it");
  }
  if (file.size() > (4u << 20)) return InvalidArgumentError(where + " is larger than 4 MiB");
  std::string text(file.size(), '\0');
  size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::read(file.fd(), text.data() + done, text.size() - done);
    if (n <= 0) return FailedPreconditionError(where + " cannot be read");
    done += static_cast<size_t>(n);
  }
  return Parse(text, where);
}

StatusOr<AccessTokens> AccessTokens::Parse(const std::string& text, const std::string& origin) {
  AccessTokens tokens;
  std::set<std::string> names;
  std::set<Sha256Digest> hashes;
  std::istringstream lines(text);
  int number = 0;
  for (std::string line; std::getline(lines, line);) {
    ++number;
    const std::string where = origin + " line " + std::to_string(number);
    std::istringstream fields(line);
    std::string name, role, hash, extra;
    fields >> name;
    if (name.empty() || name[0] == '#') continue;
    fields >> role >> hash >> extra;
    if (hash.empty() || !(extra.empty() || extra[0] == '#')) {
      return InvalidArgumentError(where + ": expected 'NAME ROLE sha256:HEX'");
    }
    AccessToken token;
    token.name = name;
    CPFLOC_RETURN_IF_ERROR(CheckModelName("token name", name).WithContext(where));
    auto parsed_role = ParseRole("role", role);
    if (!parsed_role.ok()) return parsed_role.status().WithContext(where);
    token.role = *parsed_role;
    if (!ParseDigest(hash, &token.token_sha256)) {
      return InvalidArgumentError(where + ": the hash must be 'sha256:' and 64 hex digits "
                                          "(printf %s TOKEN | sha256sum)");
    }
    if (!names.insert(name).second) return InvalidArgumentError(where + ": name '" + name + "' is given twice");
    if (!hashes.insert(token.token_sha256).second) {
      return InvalidArgumentError(where + ": the same token hash is given twice");
    }
    tokens.tokens_.push_back(std::move(token));
  }
  return tokens;
}

const AccessToken* AccessTokens::Find(std::string_view token) const {
  const Sha256Digest digest = Sha256(token);
  const AccessToken* found = nullptr;
  for (const AccessToken& entry : tokens_) {
    const bool same = CRYPTO_memcmp(entry.token_sha256.data(), digest.data(), digest.size()) == 0;
    if (same) found = &entry;
  }
  return found;
}

}  // namespace cpfloc::server
