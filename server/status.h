#pragma once
// gRPC statuses as the service answers them, and log fields that a client
// cannot forge (ids and messages come from the network).
#include <grpcpp/support/status.h>

#include <string>
#include <string_view>

#include "common/result.h"

namespace cairn::server {

inline grpc::Status Invalid(const std::string& m) { return {grpc::StatusCode::INVALID_ARGUMENT, m}; }
inline grpc::Status NotFound(const std::string& m) { return {grpc::StatusCode::NOT_FOUND, m}; }
inline grpc::Status Precondition(const std::string& m) { return {grpc::StatusCode::FAILED_PRECONDITION, m}; }
inline grpc::Status Exhausted(const std::string& m) { return {grpc::StatusCode::RESOURCE_EXHAUSTED, m}; }
inline grpc::Status Internal(const std::string& m) { return {grpc::StatusCode::INTERNAL, m}; }
inline grpc::Status Cancelled(const std::string& m) { return {grpc::StatusCode::CANCELLED, m}; }

const char* CodeName(grpc::StatusCode code);

// A failed store call (Result or Status): UNAVAILABLE when a retry may
// succeed (the database went away; the store reconnects on the next call),
// INTERNAL otherwise.
template <class R>
grpc::Status StoreError(const R& r, const std::string& prefix = {}) {
  if (r.retryable()) return {grpc::StatusCode::UNAVAILABLE, prefix + r.error()};
  return Internal(prefix + r.error());
}
// NOT_FOUND for a missing record, unless the store could not be asked.
template <class R>
grpc::Status NotFoundOrUnavailable(const R& r, const std::string& prefix) {
  if (r.retryable()) return {grpc::StatusCode::UNAVAILABLE, prefix + r.error()};
  return NotFound(prefix + r.error());
}

// Bytes below 0x20, 0x7f, '"' and '\\' escaped as JSON escapes them (\n, \t, \", \\, \u00NN), so
// a value with a newline cannot start a fake log line.
std::string EscapeLogField(std::string_view value);

// The id grammar of api::CheckId as INVALID_ARGUMENT naming `field`.
grpc::Status CheckId(const std::string& id, const std::string& field);

}  // namespace cairn::server
