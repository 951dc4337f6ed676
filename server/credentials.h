#pragma once
// The listening port's credentials and the callers' checks from the
// config: TLS / mTLS (certificate files watched for renewal) or plaintext,
// which outside loopback needs insecure_plaintext; the token key; limits.
#include <memory>

#include <grpcpp/security/server_credentials.h>

#include "common/result.h"
#include "server/auth.h"
#include "server/config.h"

namespace cairn::server {

bool IsLoopbackAddress(const std::string& listen);
Result<AuthConfig> MakeAuthConfig(const ServerConfig& config);
Result<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(const ServerConfig& config,
                                                                       const Authorizer& auth);

}  // namespace cairn::server
