#pragma once
#include <cstdint>
#include <string_view>

namespace cairn {
// CRC-32 (IEEE 802.3, as zlib): guards stored and transmitted blobs.
uint32_t Crc32(std::string_view bytes);
}  // namespace cairn
