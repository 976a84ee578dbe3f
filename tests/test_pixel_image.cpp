// Pixel images (src/cloth/pixel_image.h) of the sample T-shirt: round trip, coverage, no
// mixing of front and back.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>

#include <Eigen/Core>

#include "cloth/pixel_image.h"
#include "cloth/tshirt.h"
#include "kdsm_fixture.h"

namespace kdsm {
namespace {

struct Shirt {
  cloth::Tshirt shirt;
  cloth::PixelMap map;
};

// Vertices at least 2 pixels (in their side's image) from every seam vertex — a vertex
// sharing a triangle with the other side, whose triangles are drawn into both images.
std::vector<char> clear_of_silhouette(const Shirt& s) {
  const size_t nv = s.map.side.size();
  std::vector<char> seam(nv, 0);
  for (size_t f = 0; f < s.shirt.triangles.size(); f += 3) {
    const uint32_t* t = &s.shirt.triangles[f];
    if (s.map.side[t[0]] == s.map.side[t[1]] && s.map.side[t[1]] == s.map.side[t[2]]) continue;
    seam[t[0]] = seam[t[1]] = seam[t[2]] = 1;
  }
  const float r = float(s.map.resolution);
  auto projected = [&](size_t u, int side) {
    const float col = s.map.side[u] == side ? s.map.pixel[2 * u] : r - s.map.pixel[2 * u];
    return Eigen::Vector2f(col, s.map.pixel[2 * u + 1]);
  };
  std::vector<char> clear(nv, 1);
  for (size_t v = 0; v < nv; ++v) {
    const Eigen::Vector2f p = projected(v, s.map.side[v]);
    for (size_t u = 0; u < nv && clear[v]; ++u) {
      if (seam[u] && (projected(u, s.map.side[v]) - p).norm() < 2.0f) clear[v] = 0;
    }
  }
  return clear;
}

const Shirt& shirt() {
  static const Shirt s = [] {
    Shirt x;
    x.shirt = cloth::make_tshirt({}, test::mannequin_kdsm().body);
    x.map = cloth::make_pixel_map(x.shirt.vertices, x.shirt.triangles, 128);
    return x;
  }();
  return s;
}

TEST(PixelImage, SmoothFieldRoundTripsWithSmallError) {
  const Shirt& s = shirt();
  const size_t nv = s.map.side.size();
  std::vector<float> field(3 * nv);
  for (size_t v = 0; v < nv; ++v) {
    const float x = s.shirt.vertices[3 * v], y = s.shirt.vertices[3 * v + 1], z = s.shirt.vertices[3 * v + 2];
    // A displacement-like field: centimetres, varying over ~20 cm.
    field[3 * v] = 0.02f * std::sin(30 * x);
    field[3 * v + 1] = 0.02f * std::cos(30 * y);
    field[3 * v + 2] = 0.02f * std::sin(20 * (x + z));
  }
  const cloth::PixelImage img = cloth::encode_pixels(s.map, s.shirt.vertices, s.shirt.triangles, field);
  const std::vector<float> back = cloth::decode_pixels(s.map, img);
  const std::vector<char> clear = clear_of_silhouette(s);
  double worst = 0, worst_clear = 0, sum = 0;
  for (size_t i = 0; i < field.size(); ++i) {
    const double e = std::abs(back[i] - field[i]);
    worst = std::max(worst, e);
    if (clear[i / 3]) worst_clear = std::max(worst_clear, e);
    sum += e;
  }
  std::printf("pixel round trip on a ±2 cm field: mean %.3f mm, max %.3f mm (%.3f mm away from "
              "the silhouette)\n", 1000 * sum / double(field.size()), 1000 * worst, 1000 * worst_clear);
  // Pixels are ~5.7 mm on this 128² image; the field changes by up to 0.6 mm per mm, and
  // bilinear reads of barycentrically filled pixels err by a fraction of a pixel's change.
  // At the silhouette seam triangles from both sides share pixels and errors are larger.
  EXPECT_LT(sum / double(field.size()), 0.0005);
  EXPECT_LT(worst_clear, 0.003);
  EXPECT_LT(worst, 0.02);
  const std::filesystem::path png = std::filesystem::temp_directory_path() / "kdsm_pixel_preview.png";
  cloth::write_pixel_preview(png, img);
  std::ifstream in(png, std::ios::binary);
  char magic[8];
  in.read(magic, 8);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
}

TEST(PixelImage, EveryVertexLandsOnACoveredPixel) {
  const Shirt& s = shirt();
  const std::vector<float> zero(3 * s.map.side.size(), 0.0f);
  const cloth::PixelImage img = cloth::encode_pixels(s.map, s.shirt.vertices, s.shirt.triangles, zero);
  const uint32_t r = img.resolution;
  size_t uncovered = 0;
  for (size_t v = 0; v < s.map.side.size(); ++v) {
    const int x = int(s.map.pixel[2 * v]), y = int(s.map.pixel[2 * v + 1]);
    uncovered += !img.mask[size_t(s.map.side[v]) * r * r + size_t(y) * r + size_t(x)];
  }
  EXPECT_EQ(uncovered, 0u);
}

TEST(PixelImage, FrontAndBackDoNotMix) {
  const Shirt& s = shirt();
  const size_t nv = s.map.side.size();
  std::vector<float> field(3 * nv);
  for (size_t v = 0; v < nv; ++v) {
    for (int c = 0; c < 3; ++c) field[3 * v + size_t(c)] = s.map.side[v] == 0 ? 1.0f : -1.0f;
  }
  const cloth::PixelImage img = cloth::encode_pixels(s.map, s.shirt.vertices, s.shirt.triangles, field);
  const std::vector<float> back = cloth::decode_pixels(s.map, img);
  // Away from the silhouette a vertex reads only its own side.
  const std::vector<char> clear = clear_of_silhouette(s);
  size_t checked = 0, mixed = 0;
  for (size_t v = 0; v < nv; ++v) {
    if (!clear[v]) continue;
    ++checked;
    mixed += std::abs(back[3 * v] - field[3 * v]) > 1e-5f;
  }
  EXPECT_GT(checked, nv / 2);
  EXPECT_EQ(mixed, 0u) << "of " << checked;
}

}  // namespace
}  // namespace kdsm
