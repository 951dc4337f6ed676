#pragma once
// Pieces both blob codecs (draco_codec.cpp, latent_codec.cpp) share: the
// little-endian header fields of their frames and the last step of a Draco
// encode. Private to core/codec/: it pulls in Draco's headers.
#include <draco/compression/expert_encode.h>

#include <algorithm>
#include <cstring>
#include <string>
#include <string_view>

#include "common/result.h"

namespace cairn::codec_internal {

template <class T>
void Put(std::string* out, size_t at, T v) {
  std::memcpy(out->data() + at, &v, sizeof v);
}
template <class T>
T Get(std::string_view in, size_t at) {
  T v;
  std::memcpy(&v, in.data() + at, sizeof v);
  return v;
}

// Speed 0 (smallest) .. 10 (fastest); kd-tree coding reorders points,
// sequential coding keeps them. `who` names the caller in errors.
inline Result<std::string> EncodeWithDraco(draco::ExpertEncoder& enc, int speed, bool kd_tree, const char* who) {
  speed = std::clamp(speed, 0, 10);
  enc.SetSpeedOptions(speed, speed);
  enc.SetEncodingMethod(kd_tree ? draco::POINT_CLOUD_KD_TREE_ENCODING : draco::POINT_CLOUD_SEQUENTIAL_ENCODING);
  draco::EncoderBuffer buffer;
  const draco::Status s = enc.EncodeToBuffer(&buffer);
  if (!s.ok()) return MakeError(std::string(who) + ": Draco failed: " + s.error_msg());
  return std::string(buffer.data(), buffer.size());
}

}  // namespace cairn::codec_internal
