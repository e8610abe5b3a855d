#include "server/access_control.h"

#include <grpc/grpc_security_constants.h>
#include <grpcpp/server_context.h>
#include <spdlog/spdlog.h>

#include <cctype>

#include "util/untrusted_text.h"

namespace cpfloc::server {
namespace {

std::string_view Trim(std::string_view text) {
  while (!text.empty() && (text.front() == ' ' || text.front() == '\t')) text.remove_prefix(1);
  while (!text.empty() && (text.back() == ' ' || text.back() == '\t')) text.remove_suffix(1);
  return text;
}

Status Refuse(Status status, const grpc::ServerContextBase& context, std::string_view call) {
  spdlog::warn("auth: {} from {} refused: {}", call, EchoUntrusted(context.peer()), status.ToString());
  return status;
}

}  // namespace

std::string_view BearerToken(std::string_view authorization) {
  constexpr std::string_view kScheme = "bearer ";
  authorization = Trim(authorization);
  if (authorization.size() <= kScheme.size()) return {};
  for (size_t i = 0; i < kScheme.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(authorization[i])) != kScheme[i]) return {};
  }
  return Trim(authorization.substr(kScheme.size()));
}

std::string PeerWithoutPort(const std::string& peer) {
  if (peer.rfind("ipv4:", 0) != 0 && peer.rfind("ipv6:", 0) != 0) return peer;
  const size_t colon = peer.rfind(':');
  return colon > 4 ? peer.substr(0, colon) : peer;
}

StatusOr<std::shared_ptr<const AccessControl::Policy>> AccessControl::ReadPolicy(
    const ServerConfig& config) {
  auto policy = std::make_shared<Policy>();
  const AuthSettings& auth = config.auth;
  if (!auth.tokens_file.empty()) {
    CPFLOC_ASSIGN_OR_RETURN(policy->tokens, AccessTokens::Load("auth.tokens_file", auth.tokens_file));
  }
  for (const TlsSubjectRole& mapping : auth.tls_subjects) {
    CPFLOC_ASSIGN_OR_RETURN(const Role role, ParseRole("auth.tls_subjects role", mapping.role));
    policy->tls_subjects[mapping.subject] = role;
  }
  policy->enabled = !auth.tokens_file.empty() || !auth.tls_subjects.empty();
  if (!config.metrics_token_file.empty()) {
    CPFLOC_ASSIGN_OR_RETURN(policy->metrics_tokens,
                            AccessTokens::Load("metrics.token_file", config.metrics_token_file));
    policy->metrics_enabled = true;
  }
  return std::shared_ptr<const Policy>(std::move(policy));
}

StatusOr<std::shared_ptr<AccessControl>> AccessControl::Create(const ServerConfig& config) {
  auto access = std::make_shared<AccessControl>();
  CPFLOC_ASSIGN_OR_RETURN(access->policy_, ReadPolicy(config));
  return access;
}

Status AccessControl::Reload(const ServerConfig& config) {
  CPFLOC_ASSIGN_OR_RETURN(std::shared_ptr<const Policy> fresh, ReadPolicy(config));
  std::lock_guard lock(mutex_);
  policy_ = std::move(fresh);
  return Status::Ok();
}

std::shared_ptr<const AccessControl::Policy> AccessControl::policy() const {
  std::lock_guard lock(mutex_);
  return policy_;
}

bool AccessControl::enabled() const { return policy()->enabled; }

StatusOr<Caller> AccessControl::Authorize(const grpc::ServerContextBase& context,
                                          Listener listener, Role needed,
                                          std::string_view call) const {
  const std::shared_ptr<const Policy> current = policy();
  Caller caller;
  if (!current->enabled) {
    // Reaching the admin listener (a 0600 socket, or mutual TLS) is the credential there.
    caller.name = "anonymous";
    caller.client_key = PeerWithoutPort(context.peer());
    caller.role = listener == Listener::kAdmin ? Role::kAdmin : Role::kLocalize;
  } else {
    const auto& metadata = context.client_metadata();
    const auto [first, last] = metadata.equal_range("authorization");
    const size_t headers = static_cast<size_t>(std::distance(first, last));
    if (headers > 1) {
      return Refuse(UnauthenticatedError("more than one 'authorization' metadata entry"), context, call);
    }
    if (headers == 1) {
      const std::string_view token = BearerToken(std::string_view(first->second.data(), first->second.size()));
      if (token.empty()) {
        return Refuse(UnauthenticatedError("the 'authorization' metadata must be 'Bearer TOKEN'"),
                      context, call);
      }
      const AccessToken* known = current->tokens.Find(token);
      if (known == nullptr) {
        return Refuse(UnauthenticatedError("the bearer token is not known to this server"), context, call);
      }
      caller.name = known->name;
      caller.client_key = "token:" + known->name;
      caller.role = known->role;
    } else {
      std::string subject;
      if (const auto auth = context.auth_context(); auth && auth->IsPeerAuthenticated()) {
        for (const auto& value : auth->FindPropertyValues(GRPC_X509_SUBJECT_PROPERTY_NAME)) {
          subject.assign(value.data(), value.size());
        }
      }
      const auto mapped = subject.empty() ? current->tls_subjects.end() : current->tls_subjects.find(subject);
      if (mapped == current->tls_subjects.end()) {
        return Refuse(UnauthenticatedError(
                          subject.empty()
                              ? "this server needs credentials: 'authorization: Bearer TOKEN' "
                                "metadata (cpfloc-client --token-file FILE)"
                              : "no token, and the client certificate's subject '" +
                                    EchoUntrusted(subject, 256) + "' is not in auth.tls_subjects"),
                      context, call);
      }
      caller.name = subject;
      caller.client_key = "tls:" + subject;
      caller.role = mapped->second;
    }
  }
  if (!RoleAllows(caller.role, needed)) {
    return Refuse(PermissionDeniedError("'" + EchoUntrusted(caller.name, 256) + "' has role " +
                                        RoleName(caller.role) + "; " + std::string(call) +
                                        " needs role " + RoleName(needed)),
                  context, call);
  }
  return caller;
}

int AccessControl::AuthorizeScrape(std::string_view authorization_header) const {
  const std::shared_ptr<const Policy> current = policy();
  if (!current->metrics_enabled) return 200;
  const std::string_view token = BearerToken(authorization_header);
  const AccessToken* known = token.empty() ? nullptr : current->metrics_tokens.Find(token);
  if (known == nullptr) return 401;
  return known->role == Role::kMetrics || known->role == Role::kAdmin ? 200 : 403;
}

}  // namespace cpfloc::server
