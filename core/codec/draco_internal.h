#pragma once
// Pieces both blob codecs (draco_codec.cpp, latent_codec.cpp) share: the
// little-endian header fields of their frames and the last step of a Draco
// encode. Private to core/codec/: it pulls in Draco's headers.
#include <draco/compression/expert_encode.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <new>
#include <span>
#include <string>
#include <string_view>

#include "common/bytes.h"
#include "common/result.h"

namespace cairn::codec_internal {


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

// One attribute as Cairn's encoders write it.
struct DracoAttributeSpec {
  draco::GeometryAttribute::Type type;
  draco::DataType data_type;
  int components;
};

// Draco trusts the sizes inside its bitstream: a payload of a few kB whose
// header claims 1e9 points makes it allocate for all of them before reading
// a value. This reads the bitstream's header, point count and attribute
// table (the only parts Draco sizes allocations from up front) without
// decoding, and accepts exactly the layout Cairn's encoders write: a point
// cloud of bitstream 2.3, no metadata, `points` points, one attribute
// decoder with `expected` attributes in order. `who` names the caller,
// `unit` what a Draco point is to it ("points", "cells").
Status CheckDracoLayout(std::string_view payload, uint32_t points, std::span<const DracoAttributeSpec> expected,
                        const char* who, const char* unit);

// Runs a Draco decode that may still allocate more than the host has (e.g. a
// symbol table sized from the payload) and turns an allocation failure into
// an error instead of terminating the process.
template <class Fn>
auto GuardAllocation(const char* who, Fn fn) -> decltype(fn()) {
  try {
    return fn();
  } catch (const std::bad_alloc&) {
    return MakeError(std::string(who) + ": the payload asks for more memory than this host can give; corrupt blob?");
  } catch (const std::length_error&) {
    return MakeError(std::string(who) + ": the payload declares a size no vector can hold; corrupt blob");
  }
}

}  // namespace cairn::codec_internal
