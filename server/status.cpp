#include "server/status.h"

#include "api/convert.h"

namespace cairn::server {

const char* CodeName(grpc::StatusCode code) { return api::StatusCodeName(static_cast<int>(code)); }

std::string EscapeLogField(std::string_view value) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  out.reserve(value.size());
  for (const char c : value) {
    const auto u = static_cast<unsigned char>(c);
    switch (c) {
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      default:
        if (u < 0x20 || u == 0x7f) {
          out += "\\u00";
          out += kHex[u >> 4];
          out += kHex[u & 15];
        } else {
          out += c;
        }
    }
  }
  return out;
}

grpc::Status CheckId(const std::string& id, const std::string& field) {
  if (auto st = api::CheckId(id, field); !st) return Invalid(st.error());
  return grpc::Status::OK;
}

}  // namespace cairn::server
