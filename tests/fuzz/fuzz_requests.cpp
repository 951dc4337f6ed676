// The request messages of every RPC that carries data, parsed from the fuzz
// bytes as gRPC would, then put through the checks and conversions the
// server's handlers apply before any work (cairn_api): ids, poses, clouds
// under the server's limits, learned features against the shipped model.
// The first byte picks the message type.
#include <cstddef>
#include <cstdint>
#include <optional>

#include <google/protobuf/stubs/logging.h>

#include "api/convert.h"
#include "learned/learned_model.h"

namespace {

using namespace cairn;

const api::WireLimits kLimits{200'000, 1e5, 1e7};

const LearnedModel* Model() {
  static const std::optional<LearnedModel> model = [] {
    auto m = LoadLearnedModel(std::string(CAIRN_SOURCE_DIR) + "/models/cairn-learned.safetensors");
    return m ? std::optional<LearnedModel>(std::move(m).value()) : std::nullopt;
  }();
  return model ? &*model : nullptr;
}

void CheckScan(const v1::Scan& scan) {
  if (scan.has_cloud()) (void)api::DecodeCloud(scan.cloud(), kLimits, "scan.cloud");
  if (scan.has_learned_features() && Model()) {
    (void)api::CheckedLatent(scan.learned_features(), *Model(), "scan.learned_features", 200'000);
    (void)api::ToLeveling(scan.learned_features(), "scan.learned_features");
  }
}

void CheckSubmap(const v1::Submap& s) {
  (void)api::CheckId(s.id(), "id");
  (void)api::CheckId(s.session_id(), "session_id");
  (void)api::ToPose(s.origin(), "origin", kLimits.max_translation_m);
  if (s.has_geometry()) (void)api::DecodeCloud(s.geometry(), kLimits, "geometry");
  if (Model())
    for (const auto& f : s.learned_features()) {
      (void)api::CheckedLatent(f, *Model(), "learned_features", 200'000);
      (void)api::DecodeLatentFeatures(*Model(), f, 200'000, "learned_features");
    }
}

}  // namespace

// Protobuf logs every string field with bad UTF-8 it refuses; at tens of
// thousands of inputs a second that log is the bottleneck.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  google::protobuf::SetLogHandler(nullptr);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const void* body = data + 1;
  const int n = static_cast<int>(size - 1);
  switch (data[0] % 6) {
    case 0: {
      v1::QueryPlaceRequest r;
      if (r.ParseFromArray(body, n)) CheckScan(r.scan());
      break;
    }
    case 1: {
      v1::LocalizeRequest r;
      if (r.ParseFromArray(body, n)) CheckScan(r.scan());
      break;
    }
    case 2: {
      v1::IngestSubmapsRequest r;
      if (r.ParseFromArray(body, n))
        for (const auto& s : r.submaps()) CheckSubmap(s);
      break;
    }
    case 3: {
      v1::IngestScansRequest r;
      if (r.ParseFromArray(body, n)) {
        (void)api::CheckId(r.session_id(), "session_id");
        (void)api::ToPose(r.pose(), "pose", kLimits.max_translation_m);
        if (r.has_cloud()) (void)api::DecodeCloud(r.cloud(), kLimits, "cloud");
      }
      break;
    }
    case 4: {
      v1::GetSubmapsRequest r;
      if (r.ParseFromArray(body, n))
        for (const auto& id : r.ids()) (void)api::CheckId(id, "ids");
      break;
    }
    default: {
      v1::GetRegionRequest r;
      if (r.ParseFromArray(body, n))
        for (const auto& id : r.held_ids()) (void)api::CheckId(id, "held_ids");
      break;
    }
  }
  return 0;
}
