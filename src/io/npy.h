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

// A C-order .npy of fixed shape rows × row_shape and dtype float32 ("<f4") or float16
// ("<f2"), built in "<path>.part" by row ranges written at their offsets (pwrite), that
// survives its process: a later run opens the same .part (open_existing) to resume, reads
// rows back to verify them, and finish() renames it over path. Nothing is removed on
// destruction: the owner decides (a .part never looks like a finished file).
class NpyPartFile {
 public:
  enum class Dtype { kFloat32, kFloat16 };
  // Creates (truncating) or, with resume, opens an existing .part whose header matches;
  // a missing or mismatched one is created afresh. Throws kdsm::Error (kIo).
  NpyPartFile(std::filesystem::path path, size_t rows, std::vector<size_t> row_shape, Dtype dtype,
              bool resume);
  ~NpyPartFile();
  NpyPartFile(const NpyPartFile&) = delete;
  NpyPartFile& operator=(const NpyPartFile&) = delete;

  size_t row_values() const { return row_values_; }
  size_t row_bytes() const { return row_values_ * (dtype_ == Dtype::kFloat16 ? 2 : 4); }
  bool reopened() const { return reopened_; }  // resume found a matching .part
  const std::filesystem::path& path() const { return path_; }

  // Rows [first, first + values.size() / row_values()) from float32 values (converted to
  // float16 when the dtype is). Returns the bytes as written (for checksums).
  std::vector<uint8_t> write_rows(size_t first, std::span<const float> values);
  // Rows [first, …) from bytes already in the file's dtype (a merge copying rows).
  void write_bytes(size_t first, std::span<const uint8_t> bytes);
  // The stored bytes of rows [first, first + count).
  std::vector<uint8_t> read_rows(size_t first, size_t count) const;
  const std::string& header_bytes() const { return head_; }  // magic, version, header
  void sync();    // fsync: the rows written so far are on disk
  void finish();  // sync, close and rename .part → path
 private:
  std::filesystem::path path_, part_;
  int fd_ = -1;
  size_t rows_ = 0, row_values_ = 0, data_offset_ = 0;
  Dtype dtype_;
  bool reopened_ = false;
  std::string head_;
};

// IEEE binary16 of a float, rounded to nearest even (numpy's float32 → float16 cast).
uint16_t float_to_half(float f);
// The float of an IEEE binary16 (exact).
float half_to_float(uint16_t h);

// The byte offset of the data in a .npy file (after its header) and its dtype string, for
// copying rows raw. Throws kdsm::Error (kInput/kIo) naming the file.
size_t npy_data_offset(const std::filesystem::path& path, std::string* descr = nullptr);

// Reads rows of a float32 (or float16, converted) C-order .npy without loading it: shape()
// from the header, read_rows(first, count) by offset. Throws kdsm::Error (kInput/kIo) naming the file.
class NpyRowReader {
 public:
  explicit NpyRowReader(const std::filesystem::path& path);
  ~NpyRowReader();
  NpyRowReader(const NpyRowReader&) = delete;
  NpyRowReader& operator=(const NpyRowReader&) = delete;
  const std::vector<size_t>& shape() const { return shape_; }
  size_t rows() const { return shape_.empty() ? 0 : shape_[0]; }
  size_t row_values() const { return row_values_; }
  std::vector<float> read_rows(size_t first, size_t count) const;
 private:
  std::filesystem::path path_;
  std::FILE* file_ = nullptr;
  std::vector<size_t> shape_;
  size_t row_values_ = 0, data_offset_ = 0, item_bytes_ = 4;
};

struct NpyArray {
  std::vector<size_t> shape;
  std::vector<float> data;
};
// Reads a float32 C-order .npy. Throws kdsm::Error (kInput/kIo) naming the file.
NpyArray read_npy_f32(const std::filesystem::path& path);

}  // namespace kdsm::io
