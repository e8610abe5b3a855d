#include "server/tls_credentials.h"

#include <grpcpp/security/server_credentials.h>

#include "cpfloc/transport.h"

namespace cpfloc::server {

StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(const TlsSettings& tls,
                                                                         const std::string& setting) {
  if (!tls.enabled()) return grpc::InsecureServerCredentials();
  grpc::SslServerCredentialsOptions options;
  grpc::SslServerCredentialsOptions::PemKeyCertPair pair;
  CPFLOC_ASSIGN_OR_RETURN(pair.cert_chain, transport::ReadPemFile(setting + ".cert_file", tls.cert_file));
  CPFLOC_ASSIGN_OR_RETURN(pair.private_key, transport::ReadPemFile(setting + ".key_file", tls.key_file));
  options.pem_key_cert_pairs.push_back(std::move(pair));
  if (!tls.client_ca_file.empty()) {
    CPFLOC_ASSIGN_OR_RETURN(options.pem_root_certs,
                            transport::ReadPemFile(setting + ".client_ca_file", tls.client_ca_file));
    options.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
  }
  return grpc::SslServerCredentials(options);
}

}  // namespace cpfloc::server
