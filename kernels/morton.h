#pragma once
// Morton (Z-order) codes: spatial sorts for locality (BVH builds, query order, sample data).
#include <cstdint>

namespace kdsm::kernels {

// Spreads the low 10 bits of x to every third bit.
inline uint32_t morton_spread10(uint32_t x) {
  x &= 0x3ff;
  x = (x | (x << 16)) & 0x030000ff;
  x = (x | (x << 8)) & 0x0300f00f;
  x = (x | (x << 4)) & 0x030c30c3;
  x = (x | (x << 2)) & 0x09249249;
  return x;
}

// The Morton cell 0..1023 of u, a position scaled to [0, 1] of a box: clamped, and 0 for
// NaN (a float-to-integer conversion of NaN or of an out-of-range value is undefined).
inline uint32_t morton_cell(float u) {
  return u >= 1.0f ? 1023u : u >= 0.0f ? uint32_t(u * 1023.0f) : 0u;
}

// The 30-bit code of cell (x, y, z), each in 0..1023; x takes the highest bit of each triple.
inline uint32_t morton_code(uint32_t x, uint32_t y, uint32_t z) {
  return morton_spread10(x) << 2 | morton_spread10(y) << 1 | morton_spread10(z);
}

}  // namespace kdsm::kernels
