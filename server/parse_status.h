#pragma once
// gRPC's callback API answers a unary or server-streaming request whose
// bytes do not parse with UNIMPLEMENTED and no message, which reads as "this
// server lacks the method". This interceptor turns exactly that answer, for
// the methods of cairn.v1.MapService (whose own handlers never send an empty
// UNIMPLEMENTED), into INVALID_ARGUMENT naming the request message.
#include <memory>
#include <vector>

#include <grpcpp/support/server_interceptor.h>

namespace cairn::server {

std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> ParseStatusInterceptors();

}  // namespace cairn::server
