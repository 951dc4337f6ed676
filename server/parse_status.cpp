#include "server/parse_status.h"

#include <google/protobuf/descriptor.h>

#include <string>
#include <unordered_map>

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
  // "/cairn.v1.MapService/QueryPlace" -> "cairn.v1.QueryPlaceRequest", read
  // once from the generated descriptors (the factory runs on every call).
  ParseStatusFactory() {
    const auto* service = google::protobuf::DescriptorPool::generated_pool()->FindServiceByName("cairn.v1.MapService");
    for (int i = 0; service && i < service->method_count(); ++i) {
      const auto* m = service->method(i);
      request_type_["/cairn.v1.MapService/" + m->name()] = m->input_type()->full_name();
    }
  }
  ex::Interceptor* CreateServerInterceptor(ex::ServerRpcInfo* info) override {
    const auto it = request_type_.find(info->method());
    return it == request_type_.end() ? nullptr : new ParseStatusInterceptor(it->second);
  }

 private:
  std::unordered_map<std::string, std::string> request_type_;
};

}  // namespace

std::vector<std::unique_ptr<ex::ServerInterceptorFactoryInterface>> ParseStatusInterceptors() {
  std::vector<std::unique_ptr<ex::ServerInterceptorFactoryInterface>> out;
  out.push_back(std::make_unique<ParseStatusFactory>());
  return out;
}

}  // namespace cairn::server
