#pragma once
// Reader for the safetensors layout written by training/cairn_learned/export.py:
// u64 little-endian header length H, H bytes of JSON
//   {"<name>": {"dtype": "F32"|"I32"|"U8", "shape": [...], "data_offsets": [b, e]}, ...,
//    "__metadata__": {str: str}}
// then the raw little-endian tensor bytes (offsets relative to the end of the
// header). The JSON is parsed by hand: the learned library must not pull a
// JSON dependency into the thin client.
#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "common/result.h"

namespace cairn {

enum class TensorDType { kF32, kI32, kU8 };

struct TensorInfo {
  TensorDType dtype = TensorDType::kF32;
  std::vector<int64_t> shape;
  size_t begin = 0, end = 0;  // byte range in SafeTensors::payload
  int64_t numel() const;
};

struct SafeTensors {
  std::map<std::string, std::string> metadata;
  std::map<std::string, TensorInfo> tensors;
  std::string payload;  // every byte after the header

  const TensorInfo* Find(const std::string& name) const;
  // Element copies, decoded from little-endian; errors name the tensor and
  // what was wrong (missing, other dtype).
  Result<std::vector<float>> Floats(const std::string& name) const;
  Result<std::vector<int32_t>> Ints(const std::string& name) const;
  Result<std::vector<uint8_t>> Bytes(const std::string& name) const;
};

// Every offset and shape is checked against the payload: a truncated or
// corrupt file is an error, never an out-of-bounds read.
Result<SafeTensors> ParseSafeTensors(std::string file_bytes);
Result<SafeTensors> ReadSafeTensors(const std::string& path);

const char* DTypeName(TensorDType dtype);
std::string ShapeString(const std::vector<int64_t>& shape);  // "[3, 4]"

}  // namespace cairn
