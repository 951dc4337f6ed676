#pragma once
// Fuzz input as a file for the path-based readers: an anonymous memory file
// (memfd), named through /proc/self/fd, so no disk is touched.
#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

#include "common/crc32.h"

namespace cairn::fuzz {

class MemFile {
 public:
  MemFile(const uint8_t* data, size_t size) : fd_(memfd_create("cairn-fuzz", 0)) {
    if (fd_ >= 0 && size > 0 && write(fd_, data, size) != static_cast<ssize_t>(size)) {
      close(fd_);
      fd_ = -1;
    }
  }
  ~MemFile() {
    if (fd_ >= 0) close(fd_);
  }
  bool ok() const { return fd_ >= 0; }
  std::string path() const { return "/proc/self/fd/" + std::to_string(fd_); }

 private:
  int fd_;
};

// A CRND-framed blob (Draco geometry, latent codes) from fuzz input. First
// byte odd: the frame's CRC (bytes 16..19) is recomputed over the mutated
// payload, so mutations reach the payload's parser instead of stopping at
// the checksum; even: the bytes as they are (the frame checks).
inline std::string FramedBlob(const uint8_t* data, size_t size, size_t header_bytes) {
  if (size < 1) return {};
  std::string blob(reinterpret_cast<const char*>(data + 1), size - 1);
  if ((data[0] & 1) && blob.size() >= header_bytes) {
    const uint32_t crc = Crc32(std::string_view(blob).substr(header_bytes));
    std::memcpy(blob.data() + 16, &crc, 4);
  }
  return blob;
}

}  // namespace cairn::fuzz
