// A packed scan blob (the CRNP frame and its zstd payload) as a client hands
// it to DecodePacked: never a crash, never more points than the limit
// (FramedBlob: the first byte chooses a resealed or a raw frame).
#include <cstddef>
#include <cstdint>

#include "codec/packed_codec.h"
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  cairn::PackedDecodeConfig config;
  config.max_points = 200'000;
  auto cloud = cairn::DecodePacked(cairn::fuzz::FramedBlob(data, size, cairn::kPackedHeaderBytes), config);
  if (cloud && cloud->size() > config.max_points) __builtin_trap();  // the limit must hold
  return 0;
}
