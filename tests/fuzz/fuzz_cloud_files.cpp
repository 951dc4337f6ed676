// Point cloud files a user or a dataset hands the tools: the first byte
// picks the reader (PLY, PCD, KITTI .bin, KITTI poses), the rest is the file.
#include <cstddef>
#include <cstdint>

#include "fuzz_support.h"
#include "io/kitti.h"
#include "io/pcd.h"
#include "io/ply.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  cairn::fuzz::MemFile file(data + 1, size - 1);
  if (!file.ok()) return 0;
  cairn::CloudReadConfig config;
  config.max_points = 200'000;
  switch (data[0] % 4) {
    case 0: (void)cairn::ReadPly(file.path(), config); break;
    case 1: (void)cairn::ReadPcd(file.path(), config); break;
    case 2: {
      cairn::KittiReadConfig k;
      k.max_points = 200'000;
      (void)cairn::ReadKittiBin(file.path(), k);
      break;
    }
    default: (void)cairn::ReadKittiPoses(file.path()); break;
  }
  return 0;
}
