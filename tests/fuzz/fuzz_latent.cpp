// A learned-latent blob (stored submap features or a client's query) as
// DecodeLatentBlob reads it (FramedBlob: resealed or raw frame).
#include <cstddef>
#include <cstdint>

#include "codec/latent_codec.h"
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  cairn::LatentDecodeConfig config;
  config.max_cells = 200'000;
  auto latent = cairn::DecodeLatentBlob(cairn::fuzz::FramedBlob(data, size, cairn::kLatentHeaderBytes), config);
  if (latent && latent->keys.size() > config.max_cells) __builtin_trap();
  return 0;
}
