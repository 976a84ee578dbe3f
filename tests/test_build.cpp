// The KDSM build (src/kdsm/build.h) and its file (src/kdsm/kdsm.h): round trip,
// byte-identical rebuilds, and a clear error for every kind of damaged file.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>

#include "base/error.h"
#include "body/closest_point.h"
#include "dataset/pose_sampler.h"
#include "kdsm/build.h"
#include "kdsm/cloth_reach.h"
#include "sample/mannequin.h"
#include "tests/kdsm_fixture.h"

#include <Eigen/Dense>
#include <random>

namespace kdsm {
namespace {

namespace fs = std::filesystem;

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("kdsm_test_build_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir / name;
}

std::string bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

const body::Body& mannequin() {
  static const body::Body b = sample::make_mannequin({0.015, 8});
  return b;
}

build::BuildConfig quick() {
  build::BuildConfig c = build::BuildConfig::defaults();
  c.level_set.spacing = 0.015;
  c.red_green.fine_cube = 0.03;
  return c;
}

// Every array of the model, bit for bit.
void expect_same_model(const build::Kdsm& a, const build::Kdsm& b) {
  EXPECT_EQ(a.tets.vertices, b.tets.vertices);
  EXPECT_EQ(a.tets.tets, b.tets.tets);
  EXPECT_EQ(a.tets.levels, b.tets.levels);
  EXPECT_EQ(a.tets.green, b.tets.green);
  EXPECT_EQ(a.joints, b.joints);
  EXPECT_EQ(a.weights, b.weights);
  EXPECT_EQ(a.influences, b.influences);
  EXPECT_EQ(a.body.skeleton.names, b.body.skeleton.names);
  EXPECT_EQ(a.body.skeleton.parents, b.body.skeleton.parents);
  ASSERT_EQ(a.body.skeleton.size(), b.body.skeleton.size());
  for (size_t j = 0; j < a.body.skeleton.size(); ++j) {
    EXPECT_TRUE(a.body.skeleton.rest_local[j].matrix() == b.body.skeleton.rest_local[j].matrix()) << "joint " << j;
  }
  EXPECT_EQ(a.body.mesh.vertices, b.body.mesh.vertices);
  EXPECT_EQ(a.body.mesh.triangles, b.body.mesh.triangles);
  EXPECT_EQ(a.body.mesh.weights, b.body.mesh.weights);
}

TEST(Build, FileRoundTripsEverything) {
  build::BuildReport report;
  const build::Kdsm k = build::run_build(quick(), mannequin(), &report);
  EXPECT_EQ(report.quality.inverted, 0u);
  const fs::path file = scratch("a.kdsm");
  build::write_kdsm(file.string(), k);
  const build::Kdsm back = build::read_kdsm(file.string());
  expect_same_model(back, k);
  EXPECT_EQ(back.settings_json, k.settings_json);
  ASSERT_EQ(back.body.pieces.size(), 1u);
  EXPECT_TRUE(back.body.mesh.texcoords.empty());  // the mannequin has none

  // Texture coordinates, where a body has them, travel in their own section.
  build::Kdsm textured = k;
  for (size_t v = 0; v < k.body.mesh.num_vertices(); ++v) {
    textured.body.mesh.texcoords.push_back(0.5f * float(v % 7));
    textured.body.mesh.texcoords.push_back(0.25f * float(v % 5));
  }
  build::write_kdsm(file.string(), textured);
  EXPECT_EQ(build::read_kdsm(file.string()).body.mesh.texcoords, textured.body.mesh.texcoords);
}

// The tests after the build load the sample KDSM that `kdsm build --sample` wrote for the
// CTest run (kdsm_fixture.h): it must be the model they would build themselves. Run by
// hand (no file), the CLI's code path, run_build at its defaults, stands in for it.
TEST(SampleKdsmFixture, IsTheModelTheTestsWouldBuild) {
  const build::Kdsm own = test::mannequin_kdsm_built();
  const char* file = std::getenv("KDSM_TEST_SAMPLE_KDSM");
  if (file && *file) {
    expect_same_model(build::read_kdsm(file), own);
  } else {
    expect_same_model(build::run_build(build::BuildConfig::defaults(), sample::make_mannequin(), nullptr), own);
  }
  EXPECT_GT(own.tets.num_tets(), 100000u);
}

TEST(Build, TwoBuildsWithTheSameSettingsAreByteIdentical) {
  const fs::path a = scratch("one.kdsm"), b = scratch("two.kdsm");
  build::write_kdsm(a.string(), build::run_build(quick(), mannequin(), nullptr));
  build::write_kdsm(b.string(), build::run_build(quick(), mannequin(), nullptr));
  const std::string x = bytes(a), y = bytes(b);
  EXPECT_GT(x.size(), 100000u);
  EXPECT_TRUE(x == y) << "the two files differ";
}

void expect_bad(const fs::path& file, const std::string& needle) {
  try {
    build::read_kdsm(file.string());
    FAIL() << "read a damaged file " << file;
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kInput) << e.what();
    EXPECT_NE(std::string(e.what()).find(file.filename().string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(Build, DamagedFilesAreRejectedNamingTheFileAndTheProblem) {
  const fs::path good = scratch("good.kdsm");
  build::write_kdsm(good.string(), build::run_build(quick(), mannequin(), nullptr));
  const std::string all = bytes(good);
  auto write = [&](const std::string& name, const std::string& data) {
    const fs::path p = scratch(name);
    std::ofstream(p, std::ios::binary) << data;
    return p;
  };
  expect_bad(write("cut.kdsm", all.substr(0, all.size() / 2)), "truncated");
  std::string flipped = all;
  flipped[all.size() / 3] ^= 0x40;
  expect_bad(write("flip.kdsm", flipped), "checksum");
  std::string version = all;
  version[4] = 99;
  expect_bad(write("version.kdsm", version), "version 99");
  expect_bad(write("junk.kdsm", "hello, this is not a kdsm"), "not a .kdsm file");
  try {
    build::read_kdsm(scratch("absent.kdsm").string());
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kIo);
  }
}

TEST(Build, TetgenMesherIsUsedOrClearlyUnavailable) {
  build::BuildConfig c = quick();
  c.mesher = "tetgen";
  c.red_green.fine_cube = 0.05;  // TetGen's target edge: a small mesh
#ifdef KDSM_HAVE_TETGEN
  build::BuildReport report;
  const build::Kdsm k = build::run_build(c, mannequin(), &report);
  EXPECT_GT(k.tets.num_tets(), 1000u);
  EXPECT_EQ(report.quality.inverted, 0u);
  EXPECT_EQ(nlohmann::json::parse(k.settings_json).at("mesher"), "tetgen") << k.settings_json;
#else
  try {
    build::run_build(c, mannequin(), nullptr);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kUnsupported);
    EXPECT_NE(std::string(e.what()).find("KDSM_WITH_TETGEN"), std::string::npos);
  }
#endif
  c.mesher = "delaunay";
  EXPECT_THROW(build::run_build(c, mannequin(), nullptr), Error);
}

TEST(ClothReach, IsEachPointsDistanceToThePosedBodyByBruteForce) {
  // cloth_reach (what `kdsm build --fit-gt` sets δ from) against an oracle written here:
  // the body posed by LBS in the test, and each point's distance to every triangle.
  const body::Body& b = mannequin();
  const body::BodyMesh& m = b.mesh;
  dataset::PoseSampler sampler(b.skeleton, 7);
  std::vector<body::Pose> poses;
  for (int i = 0; i < 3; ++i) poses.push_back(sampler.next().pose);
  const size_t n = 150;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> offset(-0.15, 0.15);
  std::uniform_int_distribution<size_t> pick(0, m.num_vertices() - 1);
  std::vector<std::vector<float>> points(poses.size());
  std::vector<double> oracle;
  double worst = -1;
  size_t worst_pose = 0, worst_vertex = 0;
  for (size_t p = 0; p < poses.size(); ++p) {
    std::vector<float> transforms;
    body::append_skinning_transforms(b.skeleton, poses[p], transforms);
    std::vector<Eigen::Vector3d> posed(m.num_vertices());
    for (size_t v = 0; v < m.num_vertices(); ++v) {
      Eigen::Vector3d x = Eigen::Vector3d::Zero();
      const Eigen::Vector3d r(m.vertices[3 * v], m.vertices[3 * v + 1], m.vertices[3 * v + 2]);
      for (uint32_t i = 0; i < body::kBodyInfluences; ++i) {
        const float* t = &transforms[12 * m.joints[v * body::kBodyInfluences + i]];
        const Eigen::Vector3d moved(t[0] * r[0] + t[1] * r[1] + t[2] * r[2] + t[3],
                                    t[4] * r[0] + t[5] * r[1] + t[6] * r[2] + t[7],
                                    t[8] * r[0] + t[9] * r[1] + t[10] * r[2] + t[11]);
        x += double(m.weights[v * body::kBodyInfluences + i]) * moved;
      }
      posed[v] = x;
    }
    for (size_t i = 0; i < n; ++i) {  // points scattered up to 26 cm around posed body vertices
      const Eigen::Vector3d q = posed[pick(rng)] + Eigen::Vector3d(offset(rng), offset(rng), offset(rng));
      for (int c = 0; c < 3; ++c) points[p].push_back(float(q[c]));
      const Eigen::Vector3d qf(points[p][3 * i], points[p][3 * i + 1], points[p][3 * i + 2]);
      double best = INFINITY;
      for (size_t f = 0; f < m.num_triangles(); ++f) {
        const body::ClosestPoint cp = body::closest_on_triangle(qf, posed[m.triangles[3 * f]], posed[m.triangles[3 * f + 1]],
                                                                posed[m.triangles[3 * f + 2]]);
        best = std::min(best, (cp.point - qf).norm());
      }
      oracle.push_back(best);
      if (best > worst) {
        worst = best;
        worst_pose = p;
        worst_vertex = i;
      }
    }
  }
  const kernels::Kernels k = kernels::make_kernels({kernels::Backend::kCpu});
  size_t calls = 0;
  const build::ClothReach r = build::cloth_reach(
      b, poses, n, [&](size_t p) { return points[p]; }, k, [&](size_t) { ++calls; });
  EXPECT_EQ(calls, poses.size());
  EXPECT_EQ(r.poses, poses.size());
  EXPECT_EQ(r.vertices, n);
  std::sort(oracle.begin(), oracle.end());
  std::printf("reach: max %.4f m (oracle %.4f), median %.4f (oracle %.4f)\n", r.max, worst, r.p50,
              oracle[(oracle.size() - 1) / 2]);
  EXPECT_GT(worst, 0.05);  // the points reach well out: the max is not a trivial zero
  EXPECT_NEAR(r.max, worst, 1e-5);
  EXPECT_EQ(r.pose, worst_pose);
  EXPECT_EQ(r.vertex, worst_vertex);
  EXPECT_NEAR(r.p50, oracle[(oracle.size() - 1) / 2], 1e-5);
  EXPECT_NEAR(r.p99, oracle[size_t(0.99 * double(oracle.size() - 1))], 1e-5);
  // A ground truth of the wrong size is refused, naming the pose.
  EXPECT_THROW(build::cloth_reach(b, poses, n + 1, [&](size_t p) { return points[p]; }, k), Error);
}

}  // namespace
}  // namespace kdsm
