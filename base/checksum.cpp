#include "base/checksum.h"

#include <zlib.h>

#include <algorithm>

namespace kdsm {

uint32_t crc32_of(std::span<const uint8_t> bytes, uint32_t crc) {
  size_t at = 0;
  do {
    const size_t n = std::min<size_t>(bytes.size() - at, size_t(1) << 30);
    crc = uint32_t(crc32(crc, bytes.data() + at, uInt(n)));
    at += n;
  } while (at < bytes.size());
  return crc;
}

uint32_t crc32_join(uint32_t crc_a, uint32_t crc_b, uint64_t length_b) {
  return uint32_t(crc32_combine(crc_a, crc_b, z_off_t(length_b)));
}

}  // namespace kdsm
