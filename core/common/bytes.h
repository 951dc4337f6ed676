#pragma once
// Little-endian fields at byte offsets of a blob (the frames of Cairn's
// codecs and stored blobs). memcpy: no alignment assumed.
#include <cstring>
#include <string>
#include <string_view>

namespace cairn {

template <class T>
void PutAt(std::string* out, size_t at, T v) {
  std::memcpy(out->data() + at, &v, sizeof v);
}

template <class T>
T GetAt(std::string_view in, size_t at) {
  T v;
  std::memcpy(&v, in.data() + at, sizeof v);
  return v;
}

}  // namespace cairn
