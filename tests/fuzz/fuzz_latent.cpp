// A learned-latent blob (stored submap features or a client's query) as
// DecodeLatentBlob reads it. First byte odd: the frame's CRC is recomputed
// over the mutated payload (see fuzz_draco.cpp).
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

#include "codec/latent_codec.h"
#include "common/crc32.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  std::string blob(reinterpret_cast<const char*>(data + 1), size - 1);
  if ((data[0] & 1) && blob.size() >= cairn::kLatentHeaderBytes) {
    const uint32_t crc = cairn::Crc32(std::string_view(blob).substr(cairn::kLatentHeaderBytes));
    std::memcpy(blob.data() + 16, &crc, 4);
  }
  cairn::LatentDecodeConfig config;
  config.max_cells = 200'000;
  auto latent = cairn::DecodeLatentBlob(blob, config);
  if (latent && latent->keys.size() > config.max_cells) __builtin_trap();
  return 0;
}
