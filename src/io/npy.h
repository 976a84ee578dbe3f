#pragma once
// NumPy .npy files (format version 1.0, little-endian, C order), for results a user loads
// with numpy.load.
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <span>
#include <vector>

namespace kdsm::io {

// Writes `data` with `shape` (product must equal data.size()) atomically.
void write_npy(const std::filesystem::path& path, std::span<const float> data,
               std::span<const size_t> shape);
void write_npy(const std::filesystem::path& path, std::span<const uint32_t> data,
               std::span<const size_t> shape);

// A float32 .npy of shape rows × row_shape, written row by row in any order (results that
// finish out of order, arrays too large for memory) into "<path>.part", renamed over path
// by finish() once every row has been written. Destroyed unfinished, it removes the .part
// file: an interrupted run never leaves a file that looks complete. Not thread-safe: one
// writer at a time (run_drape's callback is serialised).
class NpyRowWriter {
 public:
  NpyRowWriter(std::filesystem::path path, size_t rows, std::vector<size_t> row_shape);
  ~NpyRowWriter();
  NpyRowWriter(const NpyRowWriter&) = delete;
  NpyRowWriter& operator=(const NpyRowWriter&) = delete;

  size_t row_size() const { return row_size_; }  // floats per row
  // values: row_size() floats. Throws kdsm::Error (kIo) when the write fails.
  void write_row(size_t row, std::span<const float> values);
  // Throws kdsm::Error (kInternal) when a row is missing, kIo when the rename fails.
  void finish();

 private:
  std::filesystem::path path_, part_;
  std::FILE* file_ = nullptr;
  size_t rows_ = 0, row_size_ = 0, data_offset_ = 0;
  std::vector<uint8_t> written_;
};

struct NpyArray {
  std::vector<size_t> shape;
  std::vector<float> data;
};
// Reads a float32 C-order .npy. Throws kdsm::Error (kInput/kIo) naming the file.
NpyArray read_npy_f32(const std::filesystem::path& path);

}  // namespace kdsm::io
