#include "io/npy.h"

#include <fstream>
#include <unistd.h>
#include <numeric>
#include <string>

#include "error.h"
#include "io/atomic_file.h"

namespace kdsm::io {
namespace {

std::string header(const char* descr, std::span<const size_t> shape) {
  std::string dims;
  for (size_t i = 0; i < shape.size(); ++i) dims += (i ? ", " : "") + std::to_string(shape[i]);
  if (shape.size() == 1) dims += ",";  // Python's one-tuple "(3,)"
  std::string h = std::string("{'descr': '") + descr + "', 'fortran_order': False, 'shape': (" +
                  dims + "), }";
  // Magic (6) + version (2) + length (2) + header + '\n' is padded to a multiple of 64.
  const size_t total = 10 + h.size() + 1;
  h.append((64 - total % 64) % 64, ' ');
  h += '\n';
  return h;
}

template <typename T>
void write_any(const std::filesystem::path& path, std::span<const T> data,
               std::span<const size_t> shape, const char* descr) {
  const size_t count = std::accumulate(shape.begin(), shape.end(), size_t(1),
                                       std::multiplies<>());
  if (count != data.size()) {
    throw Error("io", ErrorKind::kInternal,
                path.string() + ": shape holds " + std::to_string(count) + " values, data " +
                    std::to_string(data.size()));
  }
  write_atomically(path, [&](std::ostream& out) {
    const std::string h = header(descr, shape);
    const unsigned char preamble[8] = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0};
    out.write(reinterpret_cast<const char*>(preamble), 8);
    const uint16_t length = uint16_t(h.size());
    const char len_bytes[2] = {char(length & 0xff), char(length >> 8)};
    out.write(len_bytes, 2);
    out.write(h.data(), std::streamsize(h.size()));
    out.write(reinterpret_cast<const char*>(data.data()), std::streamsize(data.size_bytes()));
  });
}

}  // namespace

NpyRowWriter::NpyRowWriter(std::filesystem::path path, size_t rows, std::vector<size_t> row_shape)
    : path_(std::move(path)), rows_(rows), written_(rows, 0) {
  part_ = path_;
  part_ += ".part";
  row_size_ = std::accumulate(row_shape.begin(), row_shape.end(), size_t(1), std::multiplies<>());
  std::vector<size_t> shape{rows};
  shape.insert(shape.end(), row_shape.begin(), row_shape.end());
  const std::string h = header("<f4", shape);
  file_ = std::fopen(part_.c_str(), "wb");
  if (!file_) throw Error("io", ErrorKind::kIo, "cannot write " + part_.string());
  const unsigned char preamble[10] = {0x93, 'N', 'U', 'M', 'P', 'Y', 1, 0,
                                      uint8_t(h.size() & 0xff), uint8_t(h.size() >> 8)};
  data_offset_ = sizeof(preamble) + h.size();
  if (std::fwrite(preamble, 1, sizeof(preamble), file_) != sizeof(preamble) ||
      std::fwrite(h.data(), 1, h.size(), file_) != h.size()) {
    std::fclose(file_);  // the destructor does not run for a throwing constructor
    file_ = nullptr;
    std::error_code ec;
    std::filesystem::remove(part_, ec);
    throw Error("io", ErrorKind::kIo, "cannot write " + part_.string());
  }
}

NpyRowWriter::~NpyRowWriter() {
  if (file_) {
    std::fclose(file_);
    std::error_code ec;
    std::filesystem::remove(part_, ec);
  }
}

void NpyRowWriter::write_row(size_t row, std::span<const float> values) {
  if (row >= rows_ || values.size() != row_size_ || !file_) {
    throw Error("io", ErrorKind::kInternal, path_.string() + ": bad row " + std::to_string(row));
  }
  const off_t at = off_t(data_offset_ + row * row_size_ * sizeof(float));
  if (fseeko(file_, at, SEEK_SET) != 0 ||
      std::fwrite(values.data(), sizeof(float), values.size(), file_) != values.size()) {
    throw Error("io", ErrorKind::kIo, "cannot write " + part_.string() + " (disk full?)");
  }
  written_[row] = 1;
}

void NpyRowWriter::finish() {
  for (size_t r = 0; r < rows_; ++r) {
    if (!written_[r]) {
      throw Error("io", ErrorKind::kInternal, path_.string() + ": row " + std::to_string(r) + " never written");
    }
  }
  const bool ok = std::fflush(file_) == 0 && fsync(fileno(file_)) == 0;
  const bool closed = std::fclose(file_) == 0;
  file_ = nullptr;
  std::error_code ec;
  if (!ok || !closed) {
    std::filesystem::remove(part_, ec);
    throw Error("io", ErrorKind::kIo, "cannot write " + part_.string() + " (disk full?)");
  }
  std::filesystem::rename(part_, path_, ec);
  if (ec) throw Error("io", ErrorKind::kIo, "cannot rename " + part_.string() + ": " + ec.message());
}

void write_npy(const std::filesystem::path& path, std::span<const float> data,
               std::span<const size_t> shape) {
  write_any(path, data, shape, "<f4");
}

void write_npy(const std::filesystem::path& path, std::span<const uint32_t> data,
               std::span<const size_t> shape) {
  write_any(path, data, shape, "<u4");
}

NpyArray read_npy_f32(const std::filesystem::path& path) {
  auto bad = [&](const std::string& why) {
    throw Error("io", ErrorKind::kInput, path.string() + ": " + why);
  };
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("io", ErrorKind::kIo, "cannot open " + path.string());
  char preamble[10];
  if (!in.read(preamble, 10) || std::string(preamble + 1, 5) != "NUMPY") bad("not a .npy file");
  if (preamble[6] != 1) bad("only .npy format version 1.0 is read");
  const size_t length = size_t(uint8_t(preamble[8])) | size_t(uint8_t(preamble[9])) << 8;
  std::string h(length, '\0');
  if (!in.read(h.data(), std::streamsize(length))) bad("truncated header");
  if (h.find("'descr': '<f4'") == std::string::npos) bad("dtype is not little-endian float32");
  if (h.find("'fortran_order': False") == std::string::npos) bad("Fortran order is not read");
  const size_t open = h.find('(', h.find("'shape'"));
  const size_t close = h.find(')', open);
  if (open == std::string::npos || close == std::string::npos) bad("no shape in header");
  NpyArray array;
  const std::string dims = h.substr(open + 1, close - open - 1);
  size_t pos = 0;
  while (pos < dims.size()) {
    const size_t comma = dims.find(',', pos);
    const std::string item = dims.substr(pos, comma == std::string::npos ? std::string::npos
                                                                           : comma - pos);
    if (item.find_first_not_of(' ') != std::string::npos) array.shape.push_back(std::stoul(item));
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  const size_t count = std::accumulate(array.shape.begin(), array.shape.end(), size_t(1),
                                       std::multiplies<>());
  array.data.resize(count);
  if (!in.read(reinterpret_cast<char*>(array.data.data()), std::streamsize(count * 4))) {
    bad("truncated data: expected " + std::to_string(count) + " floats");
  }
  return array;
}

}  // namespace kdsm::io
