// The sample T-shirt (src/sample/tshirt.h) on the mannequin and ybot: a manifold tube with
// four boundary loops, well-shaped triangles, inside the KDSM and outside the body.
#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <unistd.h>
#include <map>

#include "base/error.h"
#include "body/gltf_import.h"
#include "body/skeleton.h"
#include "sample/tshirt.h"
#include "tests/kdsm_fixture.h"
#include "tetmesh/tet_locator.h"

namespace kdsm {
namespace {

struct Shape {
  size_t over_shared_edges = 0, boundary_vertices_bad = 0;
  double min_angle_deg = 180;
  double fraction_below_20deg = 0;  // triangles whose smallest angle is under 20°
};

Shape shape(const sample::Tshirt& s) {
  Shape out;
  std::map<std::pair<uint32_t, uint32_t>, int> edges;
  for (size_t f = 0; f < s.triangles.size(); f += 3) {
    Eigen::Vector3d p[3];
    for (int c = 0; c < 3; ++c) p[c] = Eigen::Map<const Eigen::Vector3f>(&s.vertices[3 * s.triangles[f + size_t(c)]]).cast<double>();
    double smallest = 180;
    for (int c = 0; c < 3; ++c) {
      const Eigen::Vector3d a = p[(c + 1) % 3] - p[c], b = p[(c + 2) % 3] - p[c];
      smallest = std::min(smallest, std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180 / M_PI);
      const auto key = std::minmax(s.triangles[f + size_t(c)], s.triangles[f + size_t((c + 1) % 3)]);
      ++edges[{key.first, key.second}];
    }
    out.min_angle_deg = std::min(out.min_angle_deg, smallest);
    out.fraction_below_20deg += smallest < 20;
  }
  out.fraction_below_20deg /= double(s.triangles.size() / 3);
  std::map<uint32_t, int> boundary_degree;
  for (const auto& [e, n] : edges) {
    out.over_shared_edges += n > 2;
    if (n == 1) {
      ++boundary_degree[e.first];
      ++boundary_degree[e.second];
    }
  }
  for (const auto& [v, d] : boundary_degree) out.boundary_vertices_bad += d != 2;
  return out;
}

// The mannequin and its shirt at default settings, made once per test process. The body
// alone: the KDSM's tets, where a test needs them, are the run's sample KDSM
// (test::mannequin_kdsm_model), not built again here.
const body::Body& mannequin() {
  static const body::Body b = sample::make_mannequin();
  return b;
}

// The body's level set (the distance field the shirt is offset in).
const levelset::LevelSet& mannequin_level_set() {
  static const levelset::LevelSet ls = levelset::run_level_set({}, mannequin());
  return ls;
}

const sample::Tshirt& default_shirt() {
  static const sample::Tshirt s = sample::make_tshirt({}, mannequin());
  return s;
}

TEST(Tshirt, MannequinShirtIsAManifoldTubeWithFourOpenings) {
  const sample::Tshirt& s = default_shirt();
  const levelset::LevelSet& ls = mannequin_level_set();
  const Shape sh = shape(s);
  std::printf("mannequin shirt: %zu vertices, %zu triangles, %zu loops, min angle %.1f°, %.2f%% "
              "of triangles under 20°\n", s.vertices.size() / 3, s.triangles.size() / 3,
              s.boundary_loops.size(), sh.min_angle_deg, 100 * sh.fraction_below_20deg);
  EXPECT_EQ(s.boundary_loops.size(), 4u);
  EXPECT_EQ(sh.over_shared_edges, 0u);
  EXPECT_EQ(sh.boundary_vertices_bad, 0u);  // every boundary vertex on exactly one loop
  // No degenerate triangle, and few poor ones (marching tetrahedra, exact cuts, Delaunay
  // flips and relaxation; measured 9.6° and under 1 %).
  EXPECT_GT(sh.min_angle_deg, 5.0);
  EXPECT_LT(sh.fraction_below_20deg, 0.02);
  EXPECT_GE(s.vertices.size() / 3, 3000u);
  EXPECT_LE(s.vertices.size() / 3, 10000u);
  // Every rest vertex is outside the body and inside the sample KDSM.
  const tetmesh::TetLocator locator(test::mannequin_kdsm_model().tets);
  size_t inside_body = 0, outside_kdsm = 0;
  for (size_t v = 0; v < s.vertices.size() / 3; ++v) {
    const Eigen::Vector3d p = Eigen::Map<const Eigen::Vector3f>(&s.vertices[3 * v]).cast<double>();
    inside_body += ls.phi.sample(p) <= 0.0;
    outside_kdsm += locator.locate(p, 1e-6) < 0;
  }
  EXPECT_EQ(inside_body, 0u);
  EXPECT_EQ(outside_kdsm, 0u);
}

// The ease: the body's own distance field (not the shirt's) puts the shirt `offset` off the
// body at the chest, offset + hem_ease at the waist cut and offset + sleeve_ease at the
// sleeve cuts — within half a grid cell (the surface is extracted at 2 cm and relaxed);
// with no ease it is `offset` everywhere.
TEST(Tshirt, EaseLoosensTheHemAndTheSleeves) {
  const body::Skeleton& sk = mannequin().skeleton;
  const auto g = body::global_transforms(sk, body::Pose::rest(sk));
  auto joint = [&](const char* n) { return g[size_t(sk.find(n))].translation(); };
  const Eigen::Vector3d up = (joint("Neck") - joint("Hips")).normalized();
  const double shoulder = 0.5 * (joint("LeftArm") + joint("RightArm")).dot(up), waist = joint("Hips").dot(up);
  for (const bool eased : {true, false}) {
    sample::TshirtConfig c;
    if (!eased) c.hem_ease = c.sleeve_ease = 0;
    const sample::Tshirt s = eased ? default_shirt() : sample::make_tshirt(c, mannequin());
    double chest = 0, hem = 0, sleeve = 0;
    int n_chest = 0, n_hem = 0, n_sleeve = 0;
    for (size_t v = 0; v < s.vertices.size() / 3; ++v) {
      const Eigen::Vector3d p = Eigen::Map<const Eigen::Vector3f>(&s.vertices[3 * v]).cast<double>();
      const double phi = mannequin_level_set().phi.sample(p), h = p.dot(up);
      const double lateral = std::abs(p.x()) - std::abs(joint("LeftArm").x());
      if (lateral < -0.05 && h > shoulder - 0.12 && h < shoulder - 0.06) chest += phi, ++n_chest;
      if (lateral < -0.05 && h < waist + 0.02) hem += phi, ++n_hem;
      if (lateral > 0.9 * 0.5 * (joint("LeftForeArm") - joint("LeftArm")).norm()) sleeve += phi, ++n_sleeve;
    }
    ASSERT_GT(n_chest, 20);
    ASSERT_GT(n_hem, 20);
    ASSERT_GT(n_sleeve, 20);
    chest /= n_chest, hem /= n_hem, sleeve /= n_sleeve;
    std::printf("%s: mean distance from the body at the chest %.1f mm, hem %.1f mm, sleeve ends %.1f mm\n",
                eased ? "eased" : "no ease", 1e3 * chest, 1e3 * hem, 1e3 * sleeve);
    const double tol = 0.004;  // metres: the relaxed surface against its field, sampled trilinearly
    // Near the chest band the hem's ramp has begun: smoothstep of at most 12 cm over the
    // shoulder–waist drop.
    const double ramp = (shoulder - (shoulder - 0.12)) / (shoulder - waist), at_chest = ramp * ramp * (3 - 2 * ramp);
    EXPECT_NEAR(chest, c.offset + 0.5 * at_chest * c.hem_ease, tol);
    EXPECT_NEAR(hem, c.offset + c.hem_ease, tol);
    EXPECT_NEAR(sleeve, c.offset + c.sleeve_ease, tol);
  }
  sample::TshirtConfig bad;
  bad.hem_ease = -0.01;
  EXPECT_THROW(sample::make_tshirt(bad, mannequin()), Error);
}

TEST(Tshirt, YbotShirtHasFourOpeningsToo) {
  const std::filesystem::path ybot =
      std::filesystem::path(__FILE__).parent_path() / ".." / ".." / "shared" / "assets" / "ybot.glb";
  if (!std::filesystem::exists(ybot)) GTEST_SKIP() << "../shared/assets/ybot.glb not found";
  const sample::Tshirt s = sample::make_tshirt({}, body::load_gltf(ybot));
  const Shape sh = shape(s);
  std::printf("ybot shirt: %zu vertices, %zu loops, min angle %.1f°, %.2f%% under 20°\n",
              s.vertices.size() / 3, s.boundary_loops.size(), sh.min_angle_deg, 100 * sh.fraction_below_20deg);
  EXPECT_EQ(s.boundary_loops.size(), 4u);
  EXPECT_EQ(sh.over_shared_edges, 0u);
  EXPECT_EQ(sh.boundary_vertices_bad, 0u);
  EXPECT_GT(sh.min_angle_deg, 5.0);
  EXPECT_LT(sh.fraction_below_20deg, 0.02);
}

}  // namespace
}  // namespace kdsm

#include "cloth/pixel_map.h"

namespace kdsm {
namespace {

// The shirt cache (make_tshirt_cached): the first call makes and stores the shirt, the
// second reads it back bit for bit; a damaged file, a changed setting or a changed body is
// made anew, never read.
TEST(Tshirt, CacheGivesTheSameShirtAndRemakesWhatChanged) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("kdsm_shirt_cache_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const body::Body& body = mannequin();
  sample::TshirtConfig config;
  config.spacing = 0.03;  // coarse: this test is about the cache
  const sample::Tshirt fresh = sample::make_tshirt(config, body);
  auto same = [](const sample::Tshirt& a, const sample::Tshirt& b) {
    return a.vertices.size() == b.vertices.size() && a.triangles == b.triangles &&
           a.boundary_loops == b.boundary_loops &&
           std::memcmp(a.vertices.data(), b.vertices.data(), a.vertices.size() * sizeof(float)) == 0;
  };
  EXPECT_TRUE(same(sample::make_tshirt_cached(config, body, dir.string()), fresh));
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir)) files.push_back(e.path());
  ASSERT_EQ(files.size(), 1u);  // no .part left behind
  EXPECT_EQ(files[0].filename().string().rfind("tshirt-", 0), 0u);
  // Read back: change the stored file's time to see that it is not rewritten.
  const auto stamp = fs::last_write_time(files[0]) - std::chrono::hours(1);
  fs::last_write_time(files[0], stamp);
  EXPECT_TRUE(same(sample::make_tshirt_cached(config, body, dir.string()), fresh));
  EXPECT_EQ(fs::last_write_time(files[0]), stamp);
  // A flipped byte in the stored vertices: the checksum refuses it and the shirt is remade.
  {
    std::fstream f(files[0], std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(40);
    const char c = char(f.get());
    f.seekp(40);
    f.put(char(c ^ 0xff));
  }
  EXPECT_TRUE(same(sample::make_tshirt_cached(config, body, dir.string()), fresh));
  EXPECT_NE(fs::last_write_time(files[0]), stamp);
  // Another offset, or a moved body vertex: another key, another shirt.
  sample::TshirtConfig looser = config;
  looser.offset = 0.03;
  const sample::Tshirt other = sample::make_tshirt_cached(looser, body, dir.string());
  EXPECT_FALSE(same(other, fresh));
  body::Body moved = body;
  moved.mesh.vertices[0] += 1e-4f;
  sample::make_tshirt_cached(config, moved, dir.string());
  size_t count = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++count;
  EXPECT_EQ(count, 3u);
  // No folder: no cache, the same shirt.
  EXPECT_TRUE(same(sample::make_tshirt_cached(config, body, ""), fresh));
  fs::remove_all(dir);
}

TEST(PixelMap, SidesFollowTheNormalAndPixelsStayInTheImage) {
  const sample::Tshirt& s = default_shirt();
  const cloth::PixelMap map = cloth::make_pixel_map(s.vertices, s.triangles, 128, 2.0f);
  size_t front = 0;
  for (size_t v = 0; v < map.side.size(); ++v) {
    front += map.side[v] == 0;
    for (int c = 0; c < 2; ++c) {
      ASSERT_GE(map.pixel[2 * v + size_t(c)], 2.0f - 1e-3f);
      ASSERT_LE(map.pixel[2 * v + size_t(c)], 126.0f + 1e-3f);
    }
  }
  EXPECT_GT(front, map.side.size() * 2 / 5);
  EXPECT_LT(front, map.side.size() * 3 / 5);
  // A vertex on the chest is front, one on the back is back; the back image is mirrored,
  // so the character's left (+X) is on the right of the front image and on the left of the
  // back image.
  size_t chest = 0, back = 0;
  double best_chest = -1, best_back = 1;
  for (size_t v = 0; v < map.side.size(); ++v) {
    const double z = s.vertices[3 * v + 2], x = s.vertices[3 * v], y = s.vertices[3 * v + 1];
    if (std::abs(x - 0.1) > 0.02 || std::abs(y - 1.25) > 0.02) continue;
    if (z > best_chest) best_chest = z, chest = v;
    if (z < best_back) best_back = z, back = v;
  }
  EXPECT_EQ(map.side[chest], 0);
  EXPECT_EQ(map.side[back], 1);
  EXPECT_GT(map.pixel[2 * chest], 64.0f);
  EXPECT_LT(map.pixel[2 * back], 64.0f);
}

}  // namespace
}  // namespace kdsm
