#include "server/parse_status.h"

#include <google/protobuf/descriptor.h>

#include <string>

namespace cairn::server {
namespace {

namespace ex = grpc::experimental;

class ParseStatusInterceptor final : public ex::Interceptor {
 public:
  explicit ParseStatusInterceptor(std::string request_type) : request_type_(std::move(request_type)) {}
  void Intercept(ex::InterceptorBatchMethods* methods) override {
    if (methods->QueryInterceptionHookPoint(ex::InterceptionHookPoints::PRE_SEND_STATUS)) {
      const grpc::Status st = methods->GetSendStatus();
      if (st.error_code() == grpc::StatusCode::UNIMPLEMENTED && st.error_message().empty())
        methods->ModifySendStatus(
            grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                         "the request bytes do not parse as " + request_type_ + " (proto/cairn/v1/cairn.proto)"));
    }
    methods->Proceed();
  }

 private:
  std::string request_type_;
};

class ParseStatusFactory final : public ex::ServerInterceptorFactoryInterface {
 public:
  ex::Interceptor* CreateServerInterceptor(ex::ServerRpcInfo* info) override {
    // "/cairn.v1.MapService/QueryPlace" -> the method's request type.
    const std::string path = info->method();
    const std::string prefix = "/cairn.v1.MapService/";
    if (path.rfind(prefix, 0) != 0) return nullptr;
    const auto* service = google::protobuf::DescriptorPool::generated_pool()->FindServiceByName("cairn.v1.MapService");
    const auto* method = service ? service->FindMethodByName(path.substr(prefix.size())) : nullptr;
    if (!method) return nullptr;
    return new ParseStatusInterceptor(method->input_type()->full_name());
  }
};

}  // namespace

std::vector<std::unique_ptr<ex::ServerInterceptorFactoryInterface>> ParseStatusInterceptors() {
  std::vector<std::unique_ptr<ex::ServerInterceptorFactoryInterface>> out;
  out.push_back(std::make_unique<ParseStatusFactory>());
  return out;
}

}  // namespace cairn::server
