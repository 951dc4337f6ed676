// A Draco geometry blob (the CRND frame and its payload) as a client or a
// store hands it to DecodeDraco: never a crash, never more points than the
// limit (FramedBlob: the first byte chooses a resealed or a raw frame).
#include <cstddef>
#include <cstdint>

#include "codec/draco_codec.h"
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  cairn::DracoDecodeConfig config;
  config.max_points = 200'000;
  auto cloud = cairn::DecodeDraco(cairn::fuzz::FramedBlob(data, size, cairn::kDracoHeaderBytes), config);
  if (cloud && cloud->size() > config.max_points) __builtin_trap();  // the limit must hold
  return 0;
}
