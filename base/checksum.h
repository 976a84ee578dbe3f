#pragma once
// CRC-32 (zlib's, the one PNG and gzip use) of bytes and of arrays of plain values: the
// dataset's chunk and file checksums and the KDSM cache's fingerprints.

#include <cstdint>
#include <span>
#include <type_traits>

namespace kdsm {

// The CRC-32 of `bytes` continued from `crc` (0 to start), in pieces of at most 1 GiB, as
// zlib takes 32-bit lengths.
uint32_t crc32_of(std::span<const uint8_t> bytes, uint32_t crc = 0);

// The same over the bytes of an array of plain values, in memory order.
template <class T>
  requires std::is_trivially_copyable_v<T>
uint32_t crc32_of_values(std::span<const T> values, uint32_t crc = 0) {
  return crc32_of({reinterpret_cast<const uint8_t*>(values.data()), values.size_bytes()}, crc);
}

// The CRC-32 of A followed by B, from crc(A), crc(B) and B's length.
uint32_t crc32_join(uint32_t crc_a, uint32_t crc_b, uint64_t length_b);

}  // namespace kdsm
