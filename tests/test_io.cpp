// NumPy and PLY writers, atomic writes (src/io/).
#include <gtest/gtest.h>

#include <filesystem>
#include <cstring>
#include <fstream>

#include "base/error.h"
#include "io/atomic_file.h"
#include "io/npy.h"
#include "io/ply.h"

namespace kdsm {
namespace {

std::filesystem::path temp_dir() {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("kdsm_test_io_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return dir;
}

TEST(Npy, RoundTripsShapeAndData) {
  const auto dir = temp_dir();
  std::vector<float> data(2 * 5 * 3);
  for (size_t i = 0; i < data.size(); ++i) data[i] = float(i) * 0.5f - 3.0f;
  const size_t shape[3] = {2, 5, 3};
  io::write_npy(dir / "a.npy", data, shape);
  const io::NpyArray back = io::read_npy_f32(dir / "a.npy");
  EXPECT_EQ(back.shape, std::vector<size_t>({2, 5, 3}));
  EXPECT_EQ(back.data, data);
  // The header is padded so the data starts on a 64-byte boundary.
  EXPECT_EQ(std::filesystem::file_size(dir / "a.npy") % 4, 0u);
  EXPECT_EQ((std::filesystem::file_size(dir / "a.npy") - data.size() * 4) % 64, 0u);
  const size_t one[1] = {4};
  io::write_npy(dir / "b.npy", std::span(data).first(4), one);
  EXPECT_EQ(io::read_npy_f32(dir / "b.npy").shape, std::vector<size_t>({4}));
  std::filesystem::remove_all(dir);
}

TEST(Npy, RowWriterFillsRowsInAnyOrderAndOnlyThenAppears) {
  const auto dir = temp_dir();
  const size_t rows = 7, cols = 5 * 3;
  std::vector<float> expect(rows * cols);
  for (size_t i = 0; i < expect.size(); ++i) expect[i] = float(i) * 0.25f - 1.0f;
  {
    io::NpyRowWriter w(dir / "rows.npy", rows, {5, 3});
    EXPECT_EQ(w.row_size(), cols);
    for (size_t r : {3u, 0u, 6u, 1u, 5u, 2u, 4u}) {
      EXPECT_FALSE(std::filesystem::exists(dir / "rows.npy"));
      w.write_row(r, std::span(expect).subspan(r * cols, cols));
    }
    w.finish();
  }
  const io::NpyArray back = io::read_npy_f32(dir / "rows.npy");
  EXPECT_EQ(back.shape, std::vector<size_t>({7, 5, 3}));
  EXPECT_EQ(back.data, expect);
  EXPECT_FALSE(std::filesystem::exists(dir / "rows.npy.part"));
  {  // a row missing: finish refuses; dropped unfinished: no file at all
    io::NpyRowWriter w(dir / "gap.npy", 3, {2});
    const float two[2] = {1, 2};
    w.write_row(0, two);
    w.write_row(2, two);
    EXPECT_THROW(w.write_row(3, two), Error);
    EXPECT_THROW(w.finish(), Error);
  }
  {
    io::NpyRowWriter w(dir / "gap2.npy", 3, {2});
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "gap.npy"));
  EXPECT_FALSE(std::filesystem::exists(dir / "gap.npy.part"));
  EXPECT_FALSE(std::filesystem::exists(dir / "gap2.npy.part"));
  std::filesystem::remove_all(dir);
}

TEST(Npy, TruncatedFileIsRejectedNamingIt) {
  const auto dir = temp_dir();
  std::vector<float> data(100, 1.0f);
  const size_t shape[1] = {100};
  io::write_npy(dir / "t.npy", data, shape);
  std::filesystem::resize_file(dir / "t.npy", 200);
  try {
    io::read_npy_f32(dir / "t.npy");
    FAIL() << "read a truncated file";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("t.npy"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos);
  }
  std::filesystem::remove_all(dir);
}

// A shape whose product is past every integer type (2^96 values) is refused with that
// number, before anything is allocated. fuzz_npy found the message's conversion of the
// count to an integer undefined for such a shape.
TEST(Npy, ShapePastEveryIntegerTypeIsRefusedWithItsCount) {
  const auto dir = temp_dir();
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (4294967296, 4294967296, 4294967296), }";
  while ((10 + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  std::string file = std::string("\x93NUMPY\x01\x00", 8);
  file += char(header.size() & 0xff);
  file += char(header.size() >> 8);
  file += header + std::string(16, '\0');
  std::ofstream(dir / "huge.npy", std::ios::binary) << file;
  try {
    io::read_npy_f32(dir / "huge.npy");
    FAIL() << "read a file claiming 2^96 values";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("huge.npy"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("claims 79228162514264337593543950336 values, the file holds 4"),
              std::string::npos)
        << e.what();
  }
  std::filesystem::remove_all(dir);
}

TEST(AtomicFile, FailedWriteLeavesNoFile) {
  const auto dir = temp_dir();
  EXPECT_THROW(io::write_atomically(dir / "x.bin",
                                    [](std::ostream& out) {
                                      out << "half";
                                      throw Error("test", ErrorKind::kInternal, "interrupted");
                                    }),
               Error);
  EXPECT_FALSE(std::filesystem::exists(dir / "x.bin"));
  EXPECT_FALSE(std::filesystem::exists(dir / "x.bin.part"));
  EXPECT_THROW(io::write_atomically(dir / "no" / "such" / "dir.bin", [](std::ostream&) {}),
               Error);
  std::filesystem::remove_all(dir);
}

TEST(Ply, WritesAHeaderAndBinaryPoints) {
  const auto dir = temp_dir();
  const std::vector<float> points = {0, 1, 2, 3, 4, 5};
  io::write_ply_points(dir / "p.ply", points);
  std::ifstream in(dir / "p.ply", std::ios::binary);
  std::string text((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(text.find("element vertex 2\n"), std::string::npos);
  const size_t body = text.find("end_header\n") + 11;
  ASSERT_EQ(text.size() - body, 24u);
  float back[6];
  std::memcpy(back, text.data() + body, 24);
  EXPECT_EQ(std::vector<float>(back, back + 6), points);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace kdsm
