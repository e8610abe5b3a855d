// gRPC listener credentials from the server's TLS settings: plaintext when no certificate is
// configured, TLS with the given certificate chain and key, and mutual TLS (clients must present
// a certificate signed by `tls.client_ca_file`) when a client CA is configured.
#pragma once

#include <grpcpp/security/server_credentials.h>

#include <memory>

#include "server/server_config.h"
#include "util/status.h"

namespace cpfloc::server {

// NotFound naming the key and the path of a file that cannot be read; InvalidArgument for a
// file that is not PEM (a certificate and key that do not match fail when the server starts).
// `setting` prefixes the keys in errors ("tls", "admin.tls").
StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(
    const TlsSettings& tls, const std::string& setting = "tls");

}  // namespace cpfloc::server
