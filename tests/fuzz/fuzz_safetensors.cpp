// A model file: the safetensors container and then the learned model built
// from it (header JSON, tensor table, metadata, shapes).
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_support.h"
#include "learned/learned_model.h"
#include "learned/safetensors.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto parsed = cairn::ParseSafeTensors(std::string(reinterpret_cast<const char*>(data), size));
  if (!parsed) return 0;
  cairn::fuzz::MemFile file(data, size);
  if (file.ok()) (void)cairn::LoadLearnedModel(file.path());
  return 0;
}
