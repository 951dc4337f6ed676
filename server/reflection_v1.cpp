#include "server/reflection_v1.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/descriptor.pb.h>

#include <set>

namespace cairn::server {
namespace {

namespace pb = google::protobuf;
using grpc::reflection::v1::ServerReflectionRequest;
using grpc::reflection::v1::ServerReflectionResponse;

// The file and the dependencies not yet sent on this stream, as the
// protocol asks (a client builds its pool from them).
void AddFile(const pb::FileDescriptor* file, std::set<std::string>* sent, ServerReflectionResponse* resp) {
  if (!sent->insert(file->name()).second) return;
  pb::FileDescriptorProto proto;
  file->CopyTo(&proto);
  resp->mutable_file_descriptor_response()->add_file_descriptor_proto(proto.SerializeAsString());
  for (int i = 0; i < file->dependency_count(); ++i) AddFile(file->dependency(i), sent, resp);
}

void NotFound(const std::string& what, ServerReflectionResponse* resp) {
  auto* e = resp->mutable_error_response();
  e->set_error_code(static_cast<int>(grpc::StatusCode::NOT_FOUND));
  e->set_error_message(what + " not found");
}

}  // namespace

grpc::Status ReflectionV1::ServerReflectionInfo(
    grpc::ServerContext* ctx, grpc::ServerReaderWriter<ServerReflectionResponse, ServerReflectionRequest>* stream) {
  const pb::DescriptorPool* pool = pb::DescriptorPool::generated_pool();
  std::set<std::string> sent;
  ServerReflectionRequest req;
  while (stream->Read(&req)) {
    ServerReflectionResponse resp;
    resp.set_valid_host(req.host());
    *resp.mutable_original_request() = req;
    switch (req.message_request_case()) {
      case ServerReflectionRequest::kListServices:
        for (const auto& s : services_) resp.mutable_list_services_response()->add_service()->set_name(s);
        break;
      case ServerReflectionRequest::kFileByFilename:
        if (const auto* f = pool->FindFileByName(req.file_by_filename()))
          AddFile(f, &sent, &resp);
        else
          NotFound("file " + req.file_by_filename(), &resp);
        break;
      case ServerReflectionRequest::kFileContainingSymbol:
        if (const auto* f = pool->FindFileContainingSymbol(req.file_containing_symbol()))
          AddFile(f, &sent, &resp);
        else
          NotFound("symbol " + req.file_containing_symbol(), &resp);
        break;
      case ServerReflectionRequest::kFileContainingExtension: {
        const auto& x = req.file_containing_extension();
        const pb::Descriptor* type = pool->FindMessageTypeByName(x.containing_type());
        const pb::FieldDescriptor* ext = type ? pool->FindExtensionByNumber(type, x.extension_number()) : nullptr;
        if (ext)
          AddFile(ext->file(), &sent, &resp);
        else
          NotFound("extension " + std::to_string(x.extension_number()) + " of " + x.containing_type(), &resp);
        break;
      }
      case ServerReflectionRequest::kAllExtensionNumbersOfType: {
        const pb::Descriptor* type = pool->FindMessageTypeByName(req.all_extension_numbers_of_type());
        if (!type) {
          NotFound("type " + req.all_extension_numbers_of_type(), &resp);
          break;
        }
        std::vector<const pb::FieldDescriptor*> exts;
        pool->FindAllExtensions(type, &exts);
        auto* out = resp.mutable_all_extension_numbers_response();
        out->set_base_type_name(type->full_name());
        for (const auto* e : exts) out->add_extension_number(e->number());
        break;
      }
      default: {
        auto* e = resp.mutable_error_response();
        e->set_error_code(static_cast<int>(grpc::StatusCode::UNIMPLEMENTED));
        e->set_error_message("no request set in ServerReflectionRequest.message_request");
      }
    }
    if (!stream->Write(resp)) break;
  }
  return ctx->IsCancelled() ? grpc::Status::CANCELLED : grpc::Status::OK;
}

}  // namespace cairn::server
