#include <draco/compression/config/compression_shared.h>

#include "codec/draco_internal.h"

namespace cairn::codec_internal {
namespace {

// Reads the Draco bitstream byte by byte; every read is bounds-checked.
class Reader {
 public:
  explicit Reader(std::string_view bytes) : bytes_(bytes) {}
  bool U8(uint8_t* v) {
    if (at_ >= bytes_.size()) return false;
    *v = static_cast<uint8_t>(bytes_[at_++]);
    return true;
  }
  bool U16(uint16_t* v) {
    uint8_t a, b;
    if (!U8(&a) || !U8(&b)) return false;
    *v = static_cast<uint16_t>(a | (b << 8));
    return true;
  }
  bool U32(uint32_t* v) {
    uint32_t u = 0;
    for (int i = 0; i < 4; ++i) {
      uint8_t b;
      if (!U8(&b)) return false;
      u |= uint32_t{b} << (8 * i);
    }
    *v = u;
    return true;
  }
  bool I32(int32_t* v) {
    uint32_t u;
    if (!U32(&u)) return false;
    *v = static_cast<int32_t>(u);
    return true;
  }
  // Draco's unsigned varint: 7 bits per byte, low groups first.
  bool Varint(uint32_t* v) {
    uint64_t value = 0;
    for (int shift = 0; shift < 35; shift += 7) {
      uint8_t b;
      if (!U8(&b)) return false;
      value |= uint64_t{b & 0x7fu} << shift;
      if (!(b & 0x80)) {
        if (value > UINT32_MAX) return false;
        *v = static_cast<uint32_t>(value);
        return true;
      }
    }
    return false;
  }
  size_t at() const { return at_; }

 private:
  std::string_view bytes_;
  size_t at_ = 0;
};

}  // namespace

Status CheckDracoLayout(std::string_view payload, uint32_t points, std::span<const DracoAttributeSpec> expected,
                        const char* who, const char* unit) {
  const std::string w(who);
  auto bad = [&](const std::string& what) {
    return Status(
        MakeError(w + ": Draco payload " + what + "; Cairn's encoders never write that (corrupt or foreign blob)"));
  };
  Reader r(payload);
  char magic[5];
  for (char& c : magic) {
    uint8_t b;
    if (!r.U8(&b)) return bad("ends inside its header");
    c = static_cast<char>(b);
  }
  if (std::string_view(magic, 5) != "DRACO") return bad("does not start with 'DRACO'");
  uint8_t major, minor, type, method;
  uint16_t flags;
  if (!r.U8(&major) || !r.U8(&minor) || !r.U8(&type) || !r.U8(&method) || !r.U16(&flags))
    return bad("ends inside its header");
  if (major != draco::kDracoPointCloudBitstreamVersionMajor || minor != draco::kDracoPointCloudBitstreamVersionMinor)
    return bad("has bitstream version " + std::to_string(major) + "." + std::to_string(minor) + ", not " +
               std::to_string(draco::kDracoPointCloudBitstreamVersionMajor) + "." +
               std::to_string(draco::kDracoPointCloudBitstreamVersionMinor));
  if (type != draco::POINT_CLOUD) return bad("is not a point cloud (encoder type " + std::to_string(type) + ")");
  if (method != draco::POINT_CLOUD_SEQUENTIAL_ENCODING && method != draco::POINT_CLOUD_KD_TREE_ENCODING)
    return bad("uses unknown encoding method " + std::to_string(method));
  if (flags & METADATA_FLAG_MASK) return bad("carries metadata");
  int32_t n;
  if (!r.I32(&n)) return bad(std::string("ends before its count of ") + unit);
  if (n < 0 || static_cast<uint32_t>(n) != points)
    return bad("claims " + std::to_string(n) + " " + unit + " where the frame header says " + std::to_string(points));
  uint8_t decoders;
  if (!r.U8(&decoders)) return bad("ends before its attribute table");
  if (decoders != 1) return bad("has " + std::to_string(decoders) + " attribute decoders, not 1");
  uint32_t attributes;
  if (!r.Varint(&attributes)) return bad("ends inside its attribute table");
  if (attributes != expected.size())
    return bad("has " + std::to_string(attributes) + " attributes, not " + std::to_string(expected.size()));
  for (size_t i = 0; i < expected.size(); ++i) {
    uint8_t att_type, data_type, components, normalized;
    uint32_t unique_id;
    if (!r.U8(&att_type) || !r.U8(&data_type) || !r.U8(&components) || !r.U8(&normalized) || !r.Varint(&unique_id))
      return bad("ends inside its attribute table");
    if (att_type != expected[i].type || data_type != expected[i].data_type || components != expected[i].components)
      return bad("attribute " + std::to_string(i) + " has type " + std::to_string(att_type) + ", data type " +
                 std::to_string(data_type) + " and " + std::to_string(components) + " components, not " +
                 std::to_string(expected[i].type) + ", " + std::to_string(expected[i].data_type) + " and " +
                 std::to_string(expected[i].components));
  }
  if (method == draco::POINT_CLOUD_KD_TREE_ENCODING) {
    // The kd-tree's own header: compression level, bit length, and a point
    // count Draco 1.5 trusts: more points than the cloud has are written past
    // its attribute buffers (found by fuzz_draco: 4e9 points in 210 bytes).
    uint8_t level;
    uint32_t bit_length, kd_points;
    if (!r.U8(&level) || !r.U32(&bit_length) || !r.U32(&kd_points)) return bad("ends inside its kd-tree header");
    if (level > 10) return bad("has kd-tree compression level " + std::to_string(level) + " (0 to 10 exist)");
    if (bit_length > 32) return bad("has a kd-tree bit length of " + std::to_string(bit_length) + " (at most 32)");
    if (kd_points != points)
      return bad("has a kd-tree of " + std::to_string(kd_points) + " " + unit + " where the frame header says " +
                 std::to_string(points));
  }
  return Status::Ok();
}

}  // namespace cairn::codec_internal
