#include "io/npy.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <numeric>
#include <string>

#include "base/error.h"
#include "base/text.h"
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

namespace {

struct Header {
  std::vector<size_t> shape;
  size_t data_offset = 0;
  size_t item_bytes = 4;  // 2 for float16
};

// The header of a little-endian float32 (or, with allow_half, float16) C-order .npy,
// checked against the file's size.
Header read_header(std::istream& in, const std::filesystem::path& path, bool allow_half = false) {
  auto bad = [&](const std::string& why) {
    throw Error("io", ErrorKind::kInput, path.string() + ": " + why);
  };
  char preamble[10];
  if (!in.read(preamble, 10) || std::string(preamble + 1, 5) != "NUMPY") bad("not a .npy file");
  if (preamble[6] != 1) bad("only .npy format version 1.0 is read");
  const size_t length = size_t(uint8_t(preamble[8])) | size_t(uint8_t(preamble[9])) << 8;
  std::string h(length, '\0');
  if (!in.read(h.data(), std::streamsize(length))) bad("truncated header");
  const bool half = allow_half && h.find("'descr': '<f2'") != std::string::npos;
  if (!half && h.find("'descr': '<f4'") == std::string::npos) {
    bad(allow_half ? "dtype is not little-endian float32 or float16" : "dtype is not little-endian float32");
  }
  if (h.find("'fortran_order': False") == std::string::npos) bad("Fortran order is not read");
  const size_t open = h.find('(', h.find("'shape'"));
  const size_t close = h.find(')', open);
  if (open == std::string::npos || close == std::string::npos) bad("no shape in header");
  Header out;
  out.data_offset = 10 + length;
  out.item_bytes = half ? 2 : 4;
  const std::string dims = h.substr(open + 1, close - open - 1);
  size_t pos = 0;
  while (pos < dims.size()) {
    const size_t comma = dims.find(',', pos);
    const std::string item = dims.substr(pos, comma == std::string::npos ? std::string::npos
                                                                           : comma - pos);
    if (item.find_first_not_of(' ') != std::string::npos) {
      if (item.find_first_not_of(" 0123456789") != std::string::npos || item.size() > 19) {
        bad("bad shape entry '" + item + "'");
      }
      out.shape.push_back(std::stoul(item));
    }
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  // The values the shape claims must be in the file: checked before anything is allocated.
  long double count = 1;
  for (size_t d : out.shape) count *= (long double)d;
  std::error_code ec;
  const uintmax_t size = std::filesystem::file_size(path, ec);
  if (!ec && count * out.item_bytes > (long double)(size - std::min<uintmax_t>(size, out.data_offset))) {
    // number_text, not a cast: the product can be past any integer type (found by fuzz_npy).
    bad("truncated data: the shape claims " + number_text(count) + " values, the file holds " +
        std::to_string((size - std::min<uintmax_t>(size, out.data_offset)) / out.item_bytes));
  }
  return out;
}

}  // namespace

NpyArray read_npy_f32(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("io", ErrorKind::kIo, "cannot open " + path.string());
  const Header h = read_header(in, path);
  NpyArray array;
  array.shape = h.shape;
  const size_t count = std::accumulate(array.shape.begin(), array.shape.end(), size_t(1),
                                       std::multiplies<>());
  array.data.resize(count);
  if (!in.read(reinterpret_cast<char*>(array.data.data()), std::streamsize(count * 4))) {
    throw Error("io", ErrorKind::kInput,
                path.string() + ": truncated data: expected " + std::to_string(count) + " floats");
  }
  return array;
}

NpyRowReader::NpyRowReader(const std::filesystem::path& path) : path_(path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("io", ErrorKind::kIo, "cannot open " + path.string());
  const Header h = read_header(in, path, true);
  shape_ = h.shape;
  data_offset_ = h.data_offset;
  item_bytes_ = h.item_bytes;
  if (shape_.empty()) throw Error("io", ErrorKind::kInput, path.string() + ": a 0-d array has no rows");
  row_values_ = std::accumulate(shape_.begin() + 1, shape_.end(), size_t(1), std::multiplies<>());
  file_ = std::fopen(path.c_str(), "rb");
  if (!file_) throw Error("io", ErrorKind::kIo, "cannot open " + path.string());
}

NpyRowReader::~NpyRowReader() {
  if (file_) std::fclose(file_);
}

std::vector<float> NpyRowReader::read_rows(size_t first, size_t count) const {
  if (first + count > rows()) {
    throw Error("io", ErrorKind::kInput,
                path_.string() + ": rows " + std::to_string(first) + ".." + std::to_string(first + count) +
                    " past its " + std::to_string(rows()));
  }
  std::vector<float> out(count * row_values_);
  if (item_bytes_ == 2) {
    std::vector<uint16_t> half(out.size());
    if (fseeko(file_, off_t(data_offset_ + first * row_values_ * 2), SEEK_SET) != 0 ||
        std::fread(half.data(), 2, half.size(), file_) != half.size()) {
      throw Error("io", ErrorKind::kIo, "cannot read rows of " + path_.string());
    }
    for (size_t i = 0; i < half.size(); ++i) out[i] = half_to_float(half[i]);
    return out;
  }
  if (fseeko(file_, off_t(data_offset_ + first * row_values_ * 4), SEEK_SET) != 0 ||
      std::fread(out.data(), 4, out.size(), file_) != out.size()) {
    throw Error("io", ErrorKind::kIo, "cannot read rows of " + path_.string());
  }
  return out;
}

float half_to_float(uint16_t h) {
  const uint32_t sign = uint32_t(h & 0x8000u) << 16, exponent = (h >> 10) & 0x1fu, mantissa = h & 0x3ffu;
  uint32_t bits;
  if (exponent == 0) {
    if (mantissa == 0) {
      bits = sign;
    } else {  // subnormal: mantissa · 2^-24, exact in float
      const float f = float(mantissa) * 0x1p-24f;
      return sign ? -f : f;
    }
  } else if (exponent == 31) {
    bits = sign | 0x7f800000u | mantissa << 13;
  } else {
    bits = sign | (exponent + 112) << 23 | mantissa << 13;
  }
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

uint16_t float_to_half(float f) {
  uint32_t x;
  std::memcpy(&x, &f, 4);
  const uint32_t sign = (x >> 16) & 0x8000u;
  const uint32_t exp = (x >> 23) & 0xffu;
  uint32_t mant = x & 0x7fffffu;
  if (exp == 0xff) return uint16_t(sign | 0x7c00u | (mant ? 0x200u : 0));  // Inf, NaN
  const int e = int(exp) - 127 + 15;
  if (e >= 31) return uint16_t(sign | 0x7c00u);  // overflow → Inf
  if (e <= 0) {
    if (e < -10) return uint16_t(sign);  // below half the smallest subnormal → ±0
    mant |= 0x800000u;                   // the implicit bit
    const int shift = 14 - e;            // 24-bit significand to a subnormal's 10 bits
    const uint32_t half = mant >> shift, rest = mant & ((1u << shift) - 1), mid = 1u << (shift - 1);
    return uint16_t(sign | (half + (rest > mid || (rest == mid && (half & 1)))));
  }
  const uint32_t half = uint32_t(e) << 10 | (mant >> 13), rest = mant & 0x1fffu;
  // Round to nearest even; a carry into the exponent is the right result (up to Inf).
  return uint16_t(sign | (half + (rest > 0x1000u || (rest == 0x1000u && (half & 1)))));
}

NpyPartFile::NpyPartFile(std::filesystem::path path, size_t rows, std::vector<size_t> row_shape,
                         Dtype dtype, bool resume)
    : path_(std::move(path)), rows_(rows), dtype_(dtype) {
  part_ = path_;
  part_ += ".part";
  row_values_ = std::accumulate(row_shape.begin(), row_shape.end(), size_t(1), std::multiplies<>());
  std::vector<size_t> shape{rows};
  shape.insert(shape.end(), row_shape.begin(), row_shape.end());
  const std::string h = header(dtype == Dtype::kFloat16 ? "<f2" : "<f4", shape);
  std::string head = std::string("\x93NUMPY\x01\x00", 8);
  head += char(h.size() & 0xff);
  head += char(h.size() >> 8);
  head += h;
  data_offset_ = head.size();
  head_ = head;
  const off_t total = off_t(data_offset_ + rows * row_bytes());
  if (resume) {
    fd_ = ::open(part_.c_str(), O_RDWR);
    if (fd_ >= 0) {
      std::string have(head.size(), '\0');
      struct stat st {};
      if (::pread(fd_, have.data(), have.size(), 0) == ssize_t(have.size()) && have == head &&
          ::fstat(fd_, &st) == 0 && st.st_size == total) {
        reopened_ = true;
        return;
      }
      ::close(fd_);
      fd_ = -1;
    }
  }
  fd_ = ::open(part_.c_str(), O_RDWR | O_CREAT | O_TRUNC, 0644);
  if (fd_ < 0) throw Error("io", ErrorKind::kIo, "cannot write " + part_.string() + ": " + std::strerror(errno));
  if (::pwrite(fd_, head.data(), head.size(), 0) != ssize_t(head.size()) || ::ftruncate(fd_, total) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd_);
    fd_ = -1;
    throw Error("io", ErrorKind::kIo, "cannot write " + part_.string() + ": " + why);
  }
}

NpyPartFile::~NpyPartFile() {
  if (fd_ >= 0) ::close(fd_);
}

size_t npy_data_offset(const std::filesystem::path& path, std::string* descr) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("io", ErrorKind::kIo, "cannot open " + path.string());
  char preamble[10];
  if (!in.read(preamble, 10) || std::string(preamble + 1, 5) != "NUMPY" || preamble[6] != 1) {
    throw Error("io", ErrorKind::kInput, path.string() + ": not a version 1.0 .npy file");
  }
  const size_t length = size_t(uint8_t(preamble[8])) | size_t(uint8_t(preamble[9])) << 8;
  std::string h(length, '\0');
  if (!in.read(h.data(), std::streamsize(length))) throw Error("io", ErrorKind::kInput, path.string() + ": truncated header");
  if (descr) {
    const size_t at = h.find("'descr': '");
    *descr = at == std::string::npos ? "" : h.substr(at + 10, 3);
  }
  return 10 + length;
}

void NpyPartFile::write_bytes(size_t first, std::span<const uint8_t> bytes) {
  if (bytes.size() % row_bytes() != 0 || first + bytes.size() / row_bytes() > rows_) {
    throw Error("io", ErrorKind::kInternal, part_.string() + ": bad row range");
  }
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::pwrite(fd_, bytes.data() + done, bytes.size() - done,
                               off_t(data_offset_ + first * row_bytes() + done));
    if (n <= 0) {
      throw Error("io", ErrorKind::kIo, "cannot write " + part_.string() + ": " +
                                            (n < 0 ? std::strerror(errno) : "no space written"));
    }
    done += size_t(n);
  }
}

std::vector<uint8_t> NpyPartFile::write_rows(size_t first, std::span<const float> values) {
  const size_t count = values.size() / row_values_;
  if (values.size() % row_values_ != 0 || first + count > rows_) {
    throw Error("io", ErrorKind::kInternal, part_.string() + ": bad row range");
  }
  std::vector<uint8_t> bytes(count * row_bytes());
  if (dtype_ == Dtype::kFloat16) {
    for (size_t i = 0; i < values.size(); ++i) {
      const uint16_t h = float_to_half(values[i]);
      std::memcpy(&bytes[2 * i], &h, 2);
    }
  } else {
    std::memcpy(bytes.data(), values.data(), bytes.size());
  }
  write_bytes(first, bytes);
  return bytes;
}

std::vector<uint8_t> NpyPartFile::read_rows(size_t first, size_t count) const {
  std::vector<uint8_t> bytes(count * row_bytes());
  if (first + count > rows_ ||
      ::pread(fd_, bytes.data(), bytes.size(), off_t(data_offset_ + first * row_bytes())) != ssize_t(bytes.size())) {
    throw Error("io", ErrorKind::kIo, "cannot read back rows of " + part_.string());
  }
  return bytes;
}

void NpyPartFile::sync() {
  if (::fsync(fd_) != 0) throw Error("io", ErrorKind::kIo, "cannot sync " + part_.string() + ": " + std::strerror(errno));
}

void NpyPartFile::finish() {
  sync();
  ::close(fd_);
  fd_ = -1;
  std::error_code ec;
  std::filesystem::rename(part_, path_, ec);
  if (ec) throw Error("io", ErrorKind::kIo, "cannot rename " + part_.string() + ": " + ec.message());
}

}  // namespace kdsm::io
