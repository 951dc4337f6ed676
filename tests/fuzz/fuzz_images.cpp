// Camera images a vehicle or a mapping session sends (scan.images,
// Submap.images): JPEG and PNG decoding (libjpeg-turbo, libpng) as grey and
// RGB, the header-only size, 16-bit depth PNGs, and the anchored-feature
// blob ("ANF1") a stored submap is loaded from. The first byte picks the
// decoder, the rest is the input. Besides not crashing, a decoder that
// succeeds must agree with itself: the pixel buffer matches its size, the
// header's size matches the decoded one, a blob written back is the same.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "camera/camera.h"
#include "camera/image_codec.h"

namespace {

void Check(bool ok) {
  if (!ok) std::abort();
}

void Image(std::string_view bytes, int channels) {
  auto image = cairn::DecodeImage(bytes, channels);
  if (!image) return;
  Check(image->channels == channels && image->width > 0 && image->height > 0);
  Check(image->pixels.size() == static_cast<size_t>(image->width) * image->height * channels);
  // The header alone says the same size (ExtractImageFeatures checks it
  // against the intrinsics before decoding).
  auto dims = cairn::ImageDimensions(bytes);
  Check(dims.ok() && dims->first == image->width && dims->second == image->height);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::string_view bytes(reinterpret_cast<const char*>(data + 1), size - 1);
  switch (data[0] % 5) {
    case 0: Image(bytes, 1); break;
    case 1: Image(bytes, 3); break;
    case 2: (void)cairn::ImageDimensions(bytes); break;
    case 3: {
      int w = -1, h = -1;
      auto px = cairn::DecodePng16(bytes, &w, &h);
      if (px) Check(w > 0 && h > 0 && px->size() == static_cast<size_t>(w) * h);
      break;
    }
    default: {
      auto f = cairn::DeserializeAnchoredFeatures(bytes);
      if (f) {
        Check(f->points.size() == f->descriptors.size());
        Check(cairn::SerializeAnchoredFeatures(*f) == bytes);
      }
      break;
    }
  }
  return 0;
}
