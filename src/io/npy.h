#pragma once
// NumPy .npy files (format version 1.0, little-endian, C order), for results a user loads
// with numpy.load.
#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

namespace kdsm::io {

// Writes `data` with `shape` (product must equal data.size()) atomically.
void write_npy(const std::filesystem::path& path, std::span<const float> data,
               std::span<const size_t> shape);
void write_npy(const std::filesystem::path& path, std::span<const uint32_t> data,
               std::span<const size_t> shape);

struct NpyArray {
  std::vector<size_t> shape;
  std::vector<float> data;
};
// Reads a float32 C-order .npy. Throws kdsm::Error (kInput/kIo) naming the file.
NpyArray read_npy_f32(const std::filesystem::path& path);

}  // namespace kdsm::io
