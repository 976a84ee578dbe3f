// Mesh readers (src/io/mesh_io.h) and the cloth ground-truth import
// (src/cloth/cloth_import.h): hand-written OBJ/PLY files, round trips of kdsm's writers,
// malformed files, and a GT folder with one problem of each kind.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "base/error.h"
#include "cloth/cloth_import.h"
#include "io/mesh_io.h"
#include "io/npy.h"
#include "io/ply.h"
#include "sample/tshirt.h"

namespace kdsm {
namespace {

namespace fs = std::filesystem;

// A fresh folder per test, removed when the test ends.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = fs::temp_directory_path() / ("kdsm_test_cloth_import_" + std::to_string(::getpid()) +
                                         "_" + info->test_suite_name() + "_" + info->name());
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }
  fs::path operator/(const std::string& name) const { return path_ / name; }

 private:
  fs::path path_;
};

void write_file(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), std::streamsize(bytes.size()));
}

template <typename T>
void append(std::string& bytes, T v) {
  bytes.append(reinterpret_cast<const char*>(&v), sizeof v);
}

// The Error thrown by f(), or a failure.
template <typename F>
Error error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e;
  }
  ADD_FAILURE() << "no kdsm::Error thrown";
  return Error("none", ErrorKind::kInternal, "");
}

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// A 3×3 grid of vertices in the z = 0 plane, 8 triangles.
io::TriMesh grid() {
  io::TriMesh m;
  for (int y = 0; y < 3; ++y) {
    for (int x = 0; x < 3; ++x) m.vertices.insert(m.vertices.end(), {0.1f * x, 0.1f * y, 0.0f});
  }
  for (uint32_t y = 0; y < 2; ++y) {
    for (uint32_t x = 0; x < 2; ++x) {
      const uint32_t a = 3 * y + x;
      m.triangles.insert(m.triangles.end(), {a, a + 1, a + 4, a, a + 4, a + 3});
    }
  }
  return m;
}

TEST(ObjReader, QuadsNegativeIndicesSlashFormsAndExtras) {
  TempDir dir;
  write_file(dir / "a.obj",
             "# a unit square and a triangle\r\n"
             "mtllib a.mtl\n"
             "o square\n"
             "v 0 0 0\n"
             "v 1 0 0 1.0\n"             // w
             "v\t1 1 0 0.5 0.5 0.5\n"    // colour
             "v +0 1e0 -0.0   # comment\n"
             "vt 0 0\nvt 1 0\nvn 0 0 1\n"
             "g group\ns off\nusemtl m\n"
             "f 1/1 2/2/1 3//1 4\n"      // quad, every index form
             "f -4 -3 -1\r\n");          // relative: vertices 1, 2, 4
  const io::TriMesh m = io::read_mesh(dir / "a.obj");
  EXPECT_EQ(m.vertices, std::vector<float>({0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, -0.0f}));
  EXPECT_EQ(m.triangles, std::vector<uint32_t>({0, 1, 2, 0, 2, 3, 0, 1, 3}));
  // The extension is matched without regard to case.
  fs::copy_file(dir / "a.obj", dir / "b.OBJ");
  EXPECT_EQ(io::read_mesh(dir / "b.OBJ").triangles, m.triangles);
}

TEST(PlyReader, AsciiWithExtraPropertiesAndElements) {
  TempDir dir;
  write_file(dir / "a.ply",
             "ply\r\n"
             "format ascii 1.0\n"
             "comment hand-written\n"
             "element material 1\n"
             "property uchar red\nproperty list uchar float coefficients\n"
             "element vertex 5\n"
             "property uchar flag\nproperty double x\nproperty float y\nproperty double z\n"
             "property float nx\nproperty uchar red\n"
             "element face 2\n"
             "property list uchar int vertex_indices\nproperty int tag\n"
             "element edge 1\n"
             "property int vertex1\nproperty int vertex2\n"
             "end_header\n"
             "255 3 0.5 0.25 1e-3\n"
             "1 0 0 0 0.1 7\n"
             "1 1 0 0 0.1 7\n"
             "1 1 1 0 0.1 7\n"
             "1 0 1 0.5 0.1 7\n"
             "1 2.5 -3 4 0.1 7\n"
             "4 0 1 2 3 11\n"   // quad
             "3 4 0 2 12\n"
             "0 1\n");
  const io::TriMesh m = io::read_mesh(dir / "a.ply");
  EXPECT_EQ(m.vertices, std::vector<float>({0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0.5f, 2.5f, -3, 4}));
  EXPECT_EQ(m.triangles, std::vector<uint32_t>({0, 1, 2, 0, 2, 3, 4, 0, 2}));
}

TEST(PlyReader, BinaryLittleEndianWithMixedTypes) {
  TempDir dir;
  std::string bytes =
      "ply\nformat binary_little_endian 1.0\n"
      "element vertex 4\n"
      "property uchar flag\nproperty float x\nproperty double y\nproperty float z\n"
      "property list uchar short extra\nproperty ushort id\n"
      "element face 2\n"
      "property int tag\nproperty list int uint vertex_indices\n"
      "element edge 1\nproperty short a\nproperty list uint uchar b\n"
      "end_header\n";
  const float xyz[4][3] = {{0.1f, 0.2f, 0.3f}, {1.5f, -2.25f, 3e-7f}, {-1e6f, 4.0f, 5.0f}, {7, 8, 9}};
  for (int v = 0; v < 4; ++v) {
    append<uint8_t>(bytes, 9);
    append<float>(bytes, xyz[v][0]);
    append<double>(bytes, double(xyz[v][1]));
    append<float>(bytes, xyz[v][2]);
    append<uint8_t>(bytes, uint8_t(v));  // v shorts in the list to skip
    for (int k = 0; k < v; ++k) append<int16_t>(bytes, int16_t(-k));
    append<uint16_t>(bytes, uint16_t(1000 + v));
  }
  append<int32_t>(bytes, -1);
  append<int32_t>(bytes, 4);  // a quad
  for (uint32_t i : {0u, 1u, 2u, 3u}) append<uint32_t>(bytes, i);
  append<int32_t>(bytes, -2);
  append<int32_t>(bytes, 3);
  for (uint32_t i : {3u, 2u, 1u}) append<uint32_t>(bytes, i);
  append<int16_t>(bytes, 5);
  append<uint32_t>(bytes, 2);
  append<uint8_t>(bytes, 1);
  append<uint8_t>(bytes, 2);
  write_file(dir / "b.ply", bytes);
  const io::TriMesh m = io::read_mesh(dir / "b.ply");
  ASSERT_EQ(m.vertices.size(), 12u);
  for (int v = 0; v < 4; ++v) {
    for (int c = 0; c < 3; ++c) EXPECT_EQ(m.vertices[size_t(3 * v + c)], xyz[v][c]) << v << " " << c;
  }
  EXPECT_EQ(m.triangles, std::vector<uint32_t>({0, 1, 2, 0, 2, 3, 3, 2, 1}));
  // One byte short: truncated, with the file named.
  write_file(dir / "c.ply", bytes.substr(0, bytes.size() - 1));
  const Error e = error_of([&] { io::read_mesh(dir / "c.ply"); });
  EXPECT_EQ(e.kind(), ErrorKind::kInput);
  EXPECT_TRUE(contains(e.what(), "c.ply") && contains(e.what(), "truncated")) << e.what();
}

TEST(MeshReaders, RoundTripKdsmWritersExactly) {
  TempDir dir;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> coord(-2.0f, 2.0f);
  std::uniform_int_distribution<int> exponent(-20, 10);
  io::TriMesh m;
  const uint32_t nv = 257;
  for (uint32_t i = 0; i < 3 * nv; ++i) m.vertices.push_back(std::ldexp(coord(rng), exponent(rng)));
  std::uniform_int_distribution<uint32_t> index(0, nv - 1);
  for (int i = 0; i < 3 * 500; ++i) m.triangles.push_back(index(rng));
  io::write_obj((dir / "m.obj").string(), m.vertices, m.triangles);
  io::write_ply_mesh(dir / "m.ply", m.vertices, m.triangles);
  for (const char* name : {"m.obj", "m.ply"}) {
    const io::TriMesh back = io::read_mesh(dir / name);
    EXPECT_EQ(back.vertices, m.vertices) << name;  // bit-exact (9 significant digits in OBJ)
    EXPECT_EQ(back.triangles, m.triangles) << name;
  }
}

TEST(MeshReaders, MalformedFilesNameTheFile) {
  TempDir dir;
  struct Case {
    const char* name;
    std::string text;
    ErrorKind kind;
    const char* says;  // also in the message
  };
  const std::string ply_head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                               "property float y\nproperty float z\nelement face 1\n"
                               "property list uchar int vertex_indices\nend_header\n";
  const Case cases[] = {
      {"short_vertex.obj", "v 0 0 0\nv 1 2\n", ErrorKind::kInput, "line 2: a vertex needs 3"},
      {"bad_number.obj", "v 0 0 0\n\nv 1 x 3\n", ErrorKind::kInput, "line 3: bad number 'x'"},
      {"out_of_range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", ErrorKind::kInput,
       "line 4: face vertex index 4 out of range (3 vertices so far)"},
      {"relative_range.obj", "v 0 0 0\nv 1 0 0\nf -1 -2 -3\n", ErrorKind::kInput,
       "line 3: face vertex index -3 out of range"},
      {"zero_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", ErrorKind::kInput, "line 4"},
      {"two_vertex_face.obj", "v 0 0 0\nv 1 0 0\nf 1 2\n", ErrorKind::kInput,
       "line 3: a face needs at least 3 vertices, got 2"},
      {"bad_face.obj", "v 0 0 0\nf 1 a 2\n", ErrorKind::kInput, "line 2: bad face vertex 'a'"},
      {"not_ply.ply", "hello\n", ErrorKind::kInput, "not a PLY file"},
      {"no_end.ply", "ply\nformat ascii 1.0\nelement vertex 3\n", ErrorKind::kInput, "no end_header"},
      {"big.ply", "ply\nformat binary_big_endian 1.0\nend_header\n", ErrorKind::kUnsupported,
       "binary_big_endian"},
      {"bad_type.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n",
       ErrorKind::kInput, "header line 4: unknown type 'quad'"},
      {"no_xyz.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n",
       ErrorKind::kInput, "lacks x, y or z"},
      {"ascii_bad.ply", ply_head + "0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n", ErrorKind::kInput,
       "bad number 'zero' in element 'vertex' item 1 of 3"},
      {"ascii_short.ply", ply_head + "0 0 0\n1 0 0\n0 1 0\n3 0 1\n", ErrorKind::kInput,
       "file ends early"},
      {"face_range.ply", ply_head + "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", ErrorKind::kInput,
       "refers to vertex 3, but there are 3 vertices"},
      {"huge_count.ply",
       "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\n"
       "property float y\nproperty float z\nend_header\n",
       ErrorKind::kInput, "4000000000 items but the file ends before them"},
      {"mesh.stl", "solid\n", ErrorKind::kUnsupported, "unknown mesh format '.stl'"},
  };
  for (const Case& c : cases) {
    write_file(dir / c.name, c.text);
    const Error e = error_of([&] { io::read_mesh(dir / c.name); });
    EXPECT_EQ(e.kind(), c.kind) << c.name << ": " << e.what();
    EXPECT_EQ(e.stage(), "mesh") << c.name;
    EXPECT_TRUE(contains(e.what(), (dir / c.name).string())) << e.what();
    EXPECT_TRUE(contains(e.what(), c.says)) << c.name << ": " << e.what();
  }
  const Error missing = error_of([&] { io::read_mesh(dir / "absent.obj"); });
  EXPECT_EQ(missing.kind(), ErrorKind::kIo);
  EXPECT_TRUE(contains(missing.what(), "absent.obj")) << missing.what();
}

TEST(RestMesh, SanityChecksNameTheFileAndNumbers) {
  EXPECT_NO_THROW(cloth::check_rest_mesh(grid(), "rest.obj"));
  auto fails_with = [](const io::TriMesh& m, const std::string& says) {
    const Error e = error_of([&] { cloth::check_rest_mesh(m, "rest.obj"); });
    EXPECT_EQ(e.kind(), ErrorKind::kInput);
    EXPECT_TRUE(contains(e.what(), "rest.obj: ") && contains(e.what(), says)) << e.what();
  };
  io::TriMesh m = grid();
  m.vertices[3 * 4 + 1] = std::numeric_limits<float>::infinity();
  fails_with(m, "1 of 9 rest vertices have non-finite coordinates, the first is vertex 4");
  m = grid();
  m.triangles[5] = 9;
  fails_with(m, "triangle 1 (0, 4, 9) refers to vertex 9, the mesh has 9 vertices");
  m = grid();
  m.triangles.insert(m.triangles.end(), {0, 1, 1});
  fails_with(m, "triangle 8 (0, 1, 1) has zero area");
  m = grid();
  m.triangles.insert(m.triangles.end(), {0, 1, 2});  // collinear along y = 0
  fails_with(m, "triangle 8 (0, 1, 2) has zero area");
  m = grid();
  m.vertices.insert(m.vertices.end(), {0.05f, 0.0f, 0.1f});
  m.triangles.insert(m.triangles.end(), {0, 4, 9});  // a fin on the diagonal edge (0, 4)
  fails_with(m, "edge (0, 4) is shared by 3 triangles");
  fails_with(io::TriMesh{{0, 0, 0}, {}}, "no triangles");
}

TEST(PoseCount, ChecksShapeFinitenessAndUnitNorm) {
  TempDir dir;
  std::vector<float> q(3 * 2 * 4, 0.0f);
  for (size_t i = 0; i < 6; ++i) q[4 * i] = 1.0f;
  const size_t shape[3] = {3, 2, 4};
  io::write_npy(dir / "poses.npy", q, shape);
  EXPECT_EQ(cloth::read_pose_count(dir / "poses.npy"), 3u);
  auto fails_with = [&](const std::vector<float>& data, std::span<const size_t> s, const std::string& says) {
    io::write_npy(dir / "bad.npy", data, s);
    const Error e = error_of([&] { cloth::read_pose_count(dir / "bad.npy"); });
    EXPECT_EQ(e.kind(), ErrorKind::kInput);
    EXPECT_TRUE(contains(e.what(), "bad.npy") && contains(e.what(), says)) << e.what();
  };
  const size_t three[3] = {2, 4, 3};
  fails_with(q, three, "shape (2, 4, 3), expected N×J×4");
  const size_t two[2] = {6, 4};
  fails_with(q, two, "shape (6, 4)");
  std::vector<float> bad = q;
  bad[4 * 3 + 1] = std::nanf("");
  fails_with(bad, shape, "pose 1 joint 1: non-finite");
  bad = q;
  bad[4 * 4] = 1.01f;
  fails_with(bad, shape, "pose 2 joint 0: quaternion of norm 1.01");
  bad = q;
  bad[4 * 4] = 1.0005f;  // within 1e-3
  io::write_npy(dir / "ok.npy", bad, shape);
  EXPECT_EQ(cloth::read_pose_count(dir / "ok.npy"), 3u);
}

// A GT folder for 6 poses: 0 and 1 good (OBJ and PLY), 2 a wrong vertex count, 3 a
// different triangle, 4 a NaN, 5 missing; plus a file that is not a mesh.
struct GtFolder {
  io::TriMesh rest = grid();
  std::vector<float> frame0, frame1;
};

GtFolder make_gt(const fs::path& gt) {
  fs::create_directories(gt);
  GtFolder g;
  g.frame0 = g.rest.vertices;
  for (float& x : g.frame0) x += 0.01f;
  g.frame1 = g.rest.vertices;
  for (size_t i = 2; i < g.frame1.size(); i += 3) g.frame1[i] = 0.3f * float(i);
  io::write_obj((gt / "frame_0000.obj").string(), g.frame0, g.rest.triangles);
  io::write_ply_mesh(gt / "frame_0001.PLY", g.frame1, g.rest.triangles);
  std::vector<float> more = g.rest.vertices;
  more.insert(more.end(), {1, 1, 1});
  io::write_obj((gt / "frame_0002.obj").string(), more, g.rest.triangles);
  std::vector<uint32_t> flipped = g.rest.triangles;
  std::swap(flipped[3 * 5 + 1], flipped[3 * 5 + 2]);
  io::write_obj((gt / "frame_0003.obj").string(), g.rest.vertices, flipped);
  std::vector<float> nan = g.rest.vertices;
  nan[3 * 6 + 2] = std::numeric_limits<float>::quiet_NaN();
  io::write_obj((gt / "frame_0004.obj").string(), nan, g.rest.triangles);
  write_file(gt / "notes.txt", "not a frame\n");
  return g;
}

TEST(ClothImport, SkipKeepsExactlyTheGoodPoses) {
  TempDir dir;
  const fs::path gt = dir / "gt";
  const GtFolder g = make_gt(gt);
  std::vector<size_t> seen;
  const cloth::ClothSequence seq = cloth::import_cloth_sequence(
      g.rest, gt, 6, cloth::OnError::kSkip, [&](size_t done, size_t total) {
        EXPECT_EQ(total, 6u);
        seen.push_back(done);
      });
  EXPECT_EQ(seen, std::vector<size_t>({1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(seq.poses, std::vector<uint32_t>({0, 1}));
  std::vector<float> expected = g.frame0;
  expected.insert(expected.end(), g.frame1.begin(), g.frame1.end());
  EXPECT_EQ(seq.positions, expected);
  ASSERT_EQ(seq.problems.size(), 4u);
  const std::string d = gt.string();
  EXPECT_EQ(seq.problems[0], d + "/frame_0002.obj: 10 vertices, the rest mesh has 9");
  EXPECT_EQ(seq.problems[1], d + "/frame_0003.obj: triangle 5 is (3, 6, 7), the rest mesh's "
                                 "triangle 5 is (3, 7, 6)");
  EXPECT_TRUE(contains(seq.problems[2], d + "/frame_0004.obj: 1 of 9 vertices have non-finite "
                                            "coordinates, the first is vertex 6"))
      << seq.problems[2];
  EXPECT_EQ(seq.problems[3], "pose 5: no file in " + d);
}

TEST(ClothImport, StopThrowsOnTheFirstProblem) {
  TempDir dir;
  const fs::path gt = dir / "gt";
  const GtFolder g = make_gt(gt);
  size_t last = 0;
  const Error e = error_of([&] {
    cloth::import_cloth_sequence(g.rest, gt, 6, cloth::OnError::kStop,
                                 [&](size_t done, size_t) { last = done; });
  });
  EXPECT_EQ(e.kind(), ErrorKind::kInput);
  EXPECT_EQ(e.message(), (gt / "frame_0002.obj").string() + ": 10 vertices, the rest mesh has 9");
  EXPECT_EQ(last, 2u);  // poses 0 and 1 were read
  // With the bad frames gone and pose 5 present, stop imports everything.
  for (const char* name : {"frame_0002.obj", "frame_0003.obj", "frame_0004.obj"}) fs::remove(gt / name);
  const cloth::ClothSequence seq = cloth::import_cloth_sequence(g.rest, gt, 2, cloth::OnError::kStop);
  EXPECT_EQ(seq.poses, std::vector<uint32_t>({0, 1}));
  EXPECT_TRUE(seq.problems.empty());
}

TEST(ClothImport, BadNamesDuplicatesAndMalformedFrames) {
  TempDir dir;
  const fs::path gt = dir / "gt";
  fs::create_directories(gt);
  const io::TriMesh rest = grid();
  io::write_obj((gt / "a_0.obj").string(), rest.vertices, rest.triangles);
  io::write_obj((gt / "b_0.obj").string(), rest.vertices, rest.triangles);    // pose 0 again
  io::write_obj((gt / "pose7_v2.obj").string(), rest.vertices, rest.triangles);  // pose 2
  io::write_obj((gt / "frame9.obj").string(), rest.vertices, rest.triangles);  // ≥ N
  io::write_obj((gt / "rest.obj").string(), rest.vertices, rest.triangles);    // no digits
  write_file(gt / "f1.obj", "v 0 0 0\nv 1 0 0\nf 1 2 3\n");                     // malformed
  const cloth::ClothSequence seq = cloth::import_cloth_sequence(rest, gt, 3, cloth::OnError::kSkip);
  EXPECT_EQ(seq.poses, std::vector<uint32_t>({2}));
  EXPECT_EQ(seq.positions, rest.vertices);
  const std::string d = gt.string();
  ASSERT_EQ(seq.problems.size(), 4u);
  EXPECT_EQ(seq.problems[0], d + "/frame9.obj: pose 9, but there are 3 poses (0..2)");
  EXPECT_TRUE(contains(seq.problems[1], d + "/rest.obj: no pose index")) << seq.problems[1];
  EXPECT_EQ(seq.problems[2], "pose 0: 2 files in " + d + " (a_0.obj, b_0.obj)");
  EXPECT_TRUE(contains(seq.problems[3], d + "/f1.obj: line 3: face vertex index 3 out of range"))
      << seq.problems[3];
  // Stop: the first problem, in the same order.
  const Error e = error_of([&] { cloth::import_cloth_sequence(rest, gt, 3, cloth::OnError::kStop); });
  EXPECT_EQ(e.message(), seq.problems[0]);
  const Error no_dir = error_of([&] { cloth::import_cloth_sequence(rest, dir / "absent", 3, cloth::OnError::kSkip); });
  EXPECT_EQ(no_dir.kind(), ErrorKind::kIo);
  EXPECT_TRUE(contains(no_dir.what(), "absent")) << no_dir.what();
}

}  // namespace
}  // namespace kdsm
