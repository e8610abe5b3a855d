// Who may call what: the one place where credentials become a caller with a role, or an
// UNAUTHENTICATED / PERMISSION_DENIED status (mapped to gRPC by grpc_status.h like any other).
//
// With auth.tokens_file (or auth.tls_subjects) set, every Localization and ModelAdmin call needs
// credentials: `authorization: Bearer TOKEN` metadata whose SHA-256 is in the tokens file, or,
// without a token, a client certificate (mutual TLS) whose subject auth.tls_subjects maps to a
// role. Missing or unknown -> UNAUTHENTICATED; a role that does not allow the call ->
// PERMISSION_DENIED. Without them, callers of the public listener may localize and callers of
// the admin listener (reachable only through its socket's permissions or mutual TLS) are
// admins. Health and reflection are not ours and stay open. SIGHUP re-reads the files.
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>

#include "server/access_tokens.h"
#include "server/server_config.h"
#include "util/status.h"

namespace grpc {
class ServerContextBase;
}

namespace cpfloc::server {

enum class Listener { kPublic, kAdmin };

struct Caller {
  std::string name;        // the token's name, the certificate's subject, or "anonymous"
  std::string client_key;  // what per-client limits count by: token, subject or peer address
  Role role = Role::kLocalize;
  bool is_admin() const { return role == Role::kAdmin; }
};

class AccessControl {
 public:
  // Reads auth.tokens_file and metrics.token_file (when set); errors name the setting and line.
  static StatusOr<std::shared_ptr<AccessControl>> Create(const ServerConfig& config);
  // SIGHUP: re-reads both files. On an error the previous tokens stay in force.
  Status Reload(const ServerConfig& config);

  // Tokens or certificate subjects are configured.
  bool enabled() const;
  // The caller of `call` (e.g. "ModelAdmin.LoadModel") on `listener`, if allowed to do what
  // needs `needed`.
  StatusOr<Caller> Authorize(const grpc::ServerContextBase& context, Listener listener,
                             Role needed, std::string_view call) const;
  // For GET /metrics: the HTTP status, 200 when metrics.token_file is not set or the
  // Authorization header carries one of its tokens with role metrics or admin; 401 without a
  // known token, 403 for another role.
  int AuthorizeScrape(std::string_view authorization_header) const;

 private:
  struct Policy {
    bool enabled = false;
    AccessTokens tokens;
    std::map<std::string, Role> tls_subjects;
    bool metrics_enabled = false;
    AccessTokens metrics_tokens;
  };
  static StatusOr<std::shared_ptr<const Policy>> ReadPolicy(const ServerConfig& config);
  std::shared_ptr<const Policy> policy() const;

  mutable std::mutex mutex_;
  std::shared_ptr<const Policy> policy_;
};

// The token of an "authorization: Bearer TOKEN" value; empty when it has another form.
std::string_view BearerToken(std::string_view authorization);
// What per-client limits count an unauthenticated caller by: gRPC's peer string without the
// port ("ipv4:10.0.0.7"), so one host's connections share a count.
std::string PeerWithoutPort(const std::string& peer);

}  // namespace cpfloc::server
