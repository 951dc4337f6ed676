// A Draco geometry blob (the CRND frame and its payload) as a client or a
// store hands it to DecodeDraco: never a crash, never more points than the
// limit. First byte odd: the frame's CRC is recomputed over the mutated
// payload, so mutations reach Draco's own parser instead of stopping at
// the checksum; even: the bytes as they are (the frame checks).
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

#include "codec/draco_codec.h"
#include "common/crc32.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  std::string blob(reinterpret_cast<const char*>(data + 1), size - 1);
  if ((data[0] & 1) && blob.size() >= cairn::kDracoHeaderBytes) {
    const uint32_t crc = cairn::Crc32(std::string_view(blob).substr(cairn::kDracoHeaderBytes));
    std::memcpy(blob.data() + 16, &crc, 4);
  }
  cairn::DracoDecodeConfig config;
  config.max_points = 200'000;
  auto cloud = cairn::DecodeDraco(blob, config);
  if (cloud && cloud->size() > config.max_points) __builtin_trap();  // the limit must hold
  return 0;
}
