#include "camera/image_codec.h"

#include <csetjmp>
#include <cstdio>
#include <cstring>

#include <jpeglib.h>
#include <png.h>

namespace cairn {

namespace {

constexpr int kMaxSide = 16384;
constexpr long kMaxJpegMemory = 512L << 20;

bool IsPng(std::string_view b) { return b.size() >= 8 && std::memcmp(b.data(), "\x89PNG\r\n\x1a\n", 8) == 0; }
bool IsJpeg(std::string_view b) {
  return b.size() >= 3 && static_cast<uint8_t>(b[0]) == 0xFF && static_cast<uint8_t>(b[1]) == 0xD8;
}

// libjpeg reports errors by calling error_exit, which must not return.
struct JpegError {
  jpeg_error_mgr mgr;
  jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};
void JpegErrorExit(j_common_ptr cinfo) {
  auto* e = reinterpret_cast<JpegError*>(cinfo->err);
  (*cinfo->err->format_message)(cinfo, e->message);
  std::longjmp(e->jump, 1);
}
void JpegSilence(j_common_ptr, int) {}

Result<Image8> DecodeJpeg(std::string_view bytes, int channels) {
  jpeg_decompress_struct cinfo;
  JpegError err;
  cinfo.err = jpeg_std_error(&err.mgr);
  err.mgr.error_exit = JpegErrorExit;
  err.mgr.emit_message = JpegSilence;
  Image8 out;
  if (setjmp(err.jump)) {
    jpeg_destroy_decompress(&cinfo);
    return MakeError(std::string("data: a broken JPEG (") + err.message + ")");
  }
  jpeg_create_decompress(&cinfo);
  // libjpeg's own buffers: a progressive JPEG keeps every coefficient of the
  // image, sized by the header (a few hundred bytes may claim 65500 x 65500,
  // tens of GB); over this it fails ("backing store not supported").
  cinfo.mem->max_memory_to_use = kMaxJpegMemory;
  jpeg_mem_src(&cinfo, reinterpret_cast<const unsigned char*>(bytes.data()), static_cast<unsigned long>(bytes.size()));
  jpeg_read_header(&cinfo, TRUE);
  // Before jpeg_start_decompress, which allocates by the header's size and
  // reads a progressive file whole.
  if (cinfo.image_width > kMaxSide || cinfo.image_height > kMaxSide) {
    jpeg_destroy_decompress(&cinfo);
    return MakeError("data: the JPEG is larger than 16384 pixels on a side");
  }
  cinfo.out_color_space = channels == 1 ? JCS_GRAYSCALE : JCS_RGB;
  jpeg_start_decompress(&cinfo);
  if (cinfo.output_width > kMaxSide || cinfo.output_height > kMaxSide || cinfo.output_components != channels) {
    jpeg_destroy_decompress(&cinfo);
    return MakeError("data: the JPEG does not decode to " + std::to_string(channels) +
                     " channels of at most 16384 pixels on a side");
  }
  out.width = static_cast<int>(cinfo.output_width);
  out.height = static_cast<int>(cinfo.output_height);
  out.channels = channels;
  out.pixels.resize(static_cast<size_t>(out.width) * out.height * channels);
  while (cinfo.output_scanline < cinfo.output_height) {
    JSAMPROW row = out.pixels.data() + static_cast<size_t>(cinfo.output_scanline) * out.width * channels;
    jpeg_read_scanlines(&cinfo, &row, 1);
  }
  jpeg_finish_decompress(&cinfo);
  jpeg_destroy_decompress(&cinfo);
  return out;
}

// libpng's simplified API: it checks sizes and reports errors as messages.
// The struct must stay where it was begun (libpng keeps a pointer to it).
Status PngHeader(std::string_view bytes, png_image& img) {
  std::memset(&img, 0, sizeof img);
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&img, bytes.data(), bytes.size()))
    return MakeError(std::string("data: a broken PNG (") + img.message + ")");
  if (img.width > kMaxSide || img.height > kMaxSide) {
    png_image_free(&img);
    return MakeError("data: the PNG is larger than 16384 pixels on a side");
  }
  return Status::Ok();
}

Result<Image8> DecodePng(std::string_view bytes, int channels) {
  png_image img;
  if (auto st = PngHeader(bytes, img); !st) return MakeError(st.error());
  // Read as RGB and made grey here with JPEG's luma weights: libpng's own
  // grey is gamma-corrected and would differ from the JPEG path.
  img.format = PNG_FORMAT_RGB;
  Image8 rgb;
  rgb.width = static_cast<int>(img.width);
  rgb.height = static_cast<int>(img.height);
  rgb.channels = 3;
  rgb.pixels.resize(PNG_IMAGE_SIZE(img));
  if (!png_image_finish_read(&img, nullptr, rgb.pixels.data(), 0, nullptr)) {
    const std::string m = img.message;
    png_image_free(&img);
    return MakeError("data: a broken PNG (" + m + ")");
  }
  if (channels == 3) return rgb;
  Image8 grey{rgb.width, rgb.height, 1, std::vector<uint8_t>(static_cast<size_t>(rgb.width) * rgb.height)};
  for (size_t i = 0; i < grey.pixels.size(); ++i) {
    const uint8_t* p = &rgb.pixels[3 * i];
    grey.pixels[i] = static_cast<uint8_t>((p[0] * 19595u + p[1] * 38470u + p[2] * 7471u + 32768u) >> 16);
  }
  return grey;
}

}  // namespace

Result<Image8> DecodeImage(std::string_view bytes, int channels) {
  if (channels != 1 && channels != 3) return MakeError("DecodeImage: channels must be 1 or 3");
  if (IsJpeg(bytes)) return DecodeJpeg(bytes, channels);
  if (IsPng(bytes)) return DecodePng(bytes, channels);
  return MakeError("data: not a JPEG or PNG image (" + std::to_string(bytes.size()) + " bytes, no known signature)");
}

Result<std::pair<int, int>> ImageDimensions(std::string_view bytes) {
  if (IsPng(bytes)) {
    png_image img;
    if (auto st = PngHeader(bytes, img); !st) return MakeError(st.error());
    png_image_free(&img);
    return std::make_pair(static_cast<int>(img.width), static_cast<int>(img.height));
  }
  if (IsJpeg(bytes)) {
    jpeg_decompress_struct cinfo;
    JpegError err;
    cinfo.err = jpeg_std_error(&err.mgr);
    err.mgr.error_exit = JpegErrorExit;
    err.mgr.emit_message = JpegSilence;
    if (setjmp(err.jump)) {
      jpeg_destroy_decompress(&cinfo);
      return MakeError(std::string("data: a broken JPEG (") + err.message + ")");
    }
    jpeg_create_decompress(&cinfo);
    jpeg_mem_src(&cinfo, reinterpret_cast<const unsigned char*>(bytes.data()), static_cast<unsigned long>(bytes.size()));
    jpeg_read_header(&cinfo, TRUE);
    const auto dims = std::make_pair(static_cast<int>(cinfo.image_width), static_cast<int>(cinfo.image_height));
    jpeg_destroy_decompress(&cinfo);
    return dims;
  }
  return MakeError("data: not a JPEG or PNG image");
}

Result<std::vector<uint16_t>> DecodePng16(std::string_view bytes, int* width, int* height) {
  if (!IsPng(bytes)) return MakeError("not a PNG");
  png_image img;
  if (auto st = PngHeader(bytes, img); !st) return MakeError(st.error());
  if (img.format != PNG_FORMAT_LINEAR_Y) {  // colour or alpha: not a depth image
    png_image_free(&img);
    return MakeError("not a 16-bit single-channel PNG");
  }
  // 16-bit grey read as linear grey: values pass through unscaled.
  img.format = PNG_FORMAT_LINEAR_Y;
  std::vector<uint16_t> px(static_cast<size_t>(img.width) * img.height);
  if (!png_image_finish_read(&img, nullptr, px.data(), 0, nullptr)) {
    const std::string m = img.message;
    png_image_free(&img);
    return MakeError("a broken PNG (" + m + ")");
  }
  *width = static_cast<int>(img.width);
  *height = static_cast<int>(img.height);
  return px;
}

Result<std::string> EncodeJpeg(const Image8& image, int quality) {
  if (image.pixels.size() != static_cast<size_t>(image.width) * image.height * image.channels ||
      (image.channels != 1 && image.channels != 3))
    return MakeError("EncodeJpeg: the pixel buffer does not match width x height x channels");
  jpeg_compress_struct cinfo;
  JpegError err;
  cinfo.err = jpeg_std_error(&err.mgr);
  err.mgr.error_exit = JpegErrorExit;
  unsigned char* buf = nullptr;
  unsigned long size = 0;
  if (setjmp(err.jump)) {
    jpeg_destroy_compress(&cinfo);
    std::free(buf);
    return MakeError(std::string("JPEG encoding failed: ") + err.message);
  }
  jpeg_create_compress(&cinfo);
  jpeg_mem_dest(&cinfo, &buf, &size);
  cinfo.image_width = static_cast<JDIMENSION>(image.width);
  cinfo.image_height = static_cast<JDIMENSION>(image.height);
  cinfo.input_components = image.channels;
  cinfo.in_color_space = image.channels == 1 ? JCS_GRAYSCALE : JCS_RGB;
  jpeg_set_defaults(&cinfo);
  jpeg_set_quality(&cinfo, quality < 1 ? 1 : quality > 100 ? 100 : quality, TRUE);
  jpeg_start_compress(&cinfo, TRUE);
  while (cinfo.next_scanline < cinfo.image_height) {
    JSAMPROW row = const_cast<uint8_t*>(image.pixels.data()) +
                   static_cast<size_t>(cinfo.next_scanline) * image.width * image.channels;
    jpeg_write_scanlines(&cinfo, &row, 1);
  }
  jpeg_finish_compress(&cinfo);
  std::string out(reinterpret_cast<const char*>(buf), size);
  jpeg_destroy_compress(&cinfo);
  std::free(buf);
  return out;
}

namespace {
Result<std::string> WritePng(png_image& img, const void* pixels) {
  png_alloc_size_t size = 0;
  if (!png_image_write_get_memory_size(img, size, 0, pixels, 0, nullptr))
    return MakeError(std::string("PNG encoding failed: ") + img.message);
  std::string out(size, '\0');
  if (!png_image_write_to_memory(&img, out.data(), &size, 0, pixels, 0, nullptr))
    return MakeError(std::string("PNG encoding failed: ") + img.message);
  out.resize(size);
  return out;
}
}  // namespace

Result<std::string> EncodePng(const Image8& image) {
  if (image.pixels.size() != static_cast<size_t>(image.width) * image.height * image.channels ||
      (image.channels != 1 && image.channels != 3))
    return MakeError("EncodePng: the pixel buffer does not match width x height x channels");
  png_image img;
  std::memset(&img, 0, sizeof img);
  img.version = PNG_IMAGE_VERSION;
  img.width = static_cast<png_uint_32>(image.width);
  img.height = static_cast<png_uint_32>(image.height);
  img.format = image.channels == 1 ? PNG_FORMAT_GRAY : PNG_FORMAT_RGB;
  return WritePng(img, image.pixels.data());
}

Result<std::string> EncodePng16(const std::vector<uint16_t>& pixels, int width, int height) {
  if (pixels.size() != static_cast<size_t>(width) * height) return MakeError("EncodePng16: wrong buffer size");
  png_image img;
  std::memset(&img, 0, sizeof img);
  img.version = PNG_IMAGE_VERSION;
  img.width = static_cast<png_uint_32>(width);
  img.height = static_cast<png_uint_32>(height);
  img.format = PNG_FORMAT_LINEAR_Y;
  return WritePng(img, pixels.data());
}

}  // namespace cairn
