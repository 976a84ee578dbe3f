// Pixel images (src/cloth/pixel_image.h) of the sample T-shirt: round trip, coverage, no
// mixing of front and back.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include <Eigen/Core>

#include "cloth/pixel_image.h"
#include "io/bitmap_font.h"
#include "sample/tshirt.h"
#include "tests/kdsm_fixture.h"

namespace kdsm {
namespace {

struct Shirt {
  sample::Tshirt shirt;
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
    x.shirt = sample::make_tshirt({}, sample::make_mannequin());
    x.map = cloth::make_pixel_map(x.shirt.vertices, x.shirt.triangles, 128);
    return x;
  }();
  return s;
}

// The 3D distance from each vertex v to the farthest vertex whose value can reach v's
// decoded value. Decoding averages, with non-negative weights, the covered pixels of v's
// 2×2 bilinear footprint on its side; each pixel holds a barycentric mix of the values of
// the three vertices of a triangle drawn into that side whose projection covers the pixel's
// centre (a superset: every such triangle whose bounding box does), or the average of the
// vertices splatted into it. So the decoded value is a convex mix of those vertices' values.
std::vector<double> footprint_reach(const Shirt& s) {
  const size_t nv = s.map.side.size();
  const int r = int(s.map.resolution);
  auto projected = [&](size_t u, int side) {
    const double col = s.map.side[u] == side ? s.map.pixel[2 * u] : r - s.map.pixel[2 * u];
    return std::array<double, 2>{col, s.map.pixel[2 * u + 1]};
  };
  std::vector<std::vector<uint32_t>> writers(2 * size_t(r) * size_t(r));
  for (size_t f = 0; f < s.shirt.triangles.size(); f += 3) {
    const uint32_t* t = &s.shirt.triangles[f];
    for (int side = 0; side < 2; ++side) {
      if (s.map.side[t[0]] != side && s.map.side[t[1]] != side && s.map.side[t[2]] != side) continue;
      double lo[2] = {1e9, 1e9}, hi[2] = {-1e9, -1e9};
      for (int c = 0; c < 3; ++c) {
        const auto p = projected(t[c], side);
        for (int k = 0; k < 2; ++k) lo[k] = std::min(lo[k], p[k]), hi[k] = std::max(hi[k], p[k]);
      }
      for (int y = std::max(0, int(std::floor(lo[1] - 0.5))); y <= std::min(r - 1, int(std::ceil(hi[1] - 0.5))); ++y) {
        for (int x = std::max(0, int(std::floor(lo[0] - 0.5))); x <= std::min(r - 1, int(std::ceil(hi[0] - 0.5))); ++x) {
          auto& w = writers[(size_t(side) * size_t(r) + size_t(y)) * size_t(r) + size_t(x)];
          w.insert(w.end(), t, t + 3);
        }
      }
    }
  }
  for (size_t v = 0; v < nv; ++v) {  // splats: a vertex into its own pixel
    const int x = std::clamp(int(s.map.pixel[2 * v]), 0, r - 1), y = std::clamp(int(s.map.pixel[2 * v + 1]), 0, r - 1);
    writers[(size_t(s.map.side[v]) * size_t(r) + size_t(y)) * size_t(r) + size_t(x)].push_back(uint32_t(v));
  }
  std::vector<double> reach(nv, 0.0);
  const Eigen::Map<const Eigen::Matrix3Xf> x(s.shirt.vertices.data(), 3, Eigen::Index(nv));
  for (size_t v = 0; v < nv; ++v) {
    const double fx = s.map.pixel[2 * v] - 0.5, fy = s.map.pixel[2 * v + 1] - 0.5;
    const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
    for (int dy = 0; dy < 2; ++dy) {
      for (int dx = 0; dx < 2; ++dx) {
        const int px = std::clamp(x0 + dx, 0, r - 1), py = std::clamp(y0 + dy, 0, r - 1);
        for (uint32_t u : writers[(size_t(s.map.side[v]) * size_t(r) + size_t(py)) * size_t(r) + size_t(px)]) {
          reach[v] = std::max(reach[v], double((x.col(Eigen::Index(u)) - x.col(Eigen::Index(v))).norm()));
        }
      }
    }
  }
  return reach;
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
  // Each component's largest gradient norm (m per m): it changes by at most G·|w − v|
  // between any two points w, v of space.
  const double gradient[3] = {0.02 * 30, 0.02 * 30, 0.02 * 20 * std::sqrt(2.0)};
  const cloth::PixelImage img = cloth::encode_pixels(s.map, s.shirt.vertices, s.shirt.triangles, field);
  const std::vector<float> back = cloth::decode_pixels(s.map, img);
  const std::vector<char> clear = clear_of_silhouette(s);
  const std::vector<double> reach = footprint_reach(s);
  double worst = 0, worst_clear = 0, sum = 0, reach_clear = 0, worst_ratio = 0;
  size_t over = 0;
  for (size_t i = 0; i < field.size(); ++i) {
    const double e = std::abs(back[i] - field[i]);
    worst = std::max(worst, e);
    if (clear[i / 3]) {
      worst_clear = std::max(worst_clear, e);
      reach_clear = std::max(reach_clear, reach[i / 3]);
    }
    sum += e;
    // The bound: a convex mix of values within `reach` of the vertex, plus the float
    // rounding of ~2 cm values (a few 1e-9 m).
    const double bound = gradient[i % 3] * reach[i / 3] + 1e-7;
    worst_ratio = std::max(worst_ratio, e / bound);
    if (e > bound && over++ < 5) ADD_FAILURE() << "vertex " << i / 3 << " channel " << i % 3 << ": error " << e << " m over the bound " << bound << " m";
  }
  double pixel = 0;  // metres per pixel: the front's x extent over its column extent
  {
    double x0 = 1e9, x1 = -1e9, c0 = 1e9, c1 = -1e9;
    for (size_t v = 0; v < nv; ++v) {
      if (s.map.side[v] != 0) continue;
      x0 = std::min(x0, double(s.shirt.vertices[3 * v])), x1 = std::max(x1, double(s.shirt.vertices[3 * v]));
      c0 = std::min(c0, double(s.map.pixel[2 * v])), c1 = std::max(c1, double(s.map.pixel[2 * v]));
    }
    pixel = (x1 - x0) / (c1 - c0);
  }
  std::printf("pixel round trip on a ±2 cm field: mean %.3f mm, max %.3f mm (%.3f mm away from "
              "the silhouette); pixel %.2f mm, footprint reach %.1f mm away from the silhouette; "
              "largest error / bound %.3f\n", 1000 * sum / double(field.size()), 1000 * worst, 1000 * worst_clear,
              1000 * pixel, 1000 * reach_clear, worst_ratio);
  EXPECT_EQ(over, 0u) << "vertices over their bound";
  // Where the surface faces the viewer, a footprint writer's vertices lie within the
  // footprint (≤ 2√2 pixels across) plus one triangle edge of the vertex: so its error is at
  // most the gradient times (2√2 pixels + the longest edge), 0.6 × (15 + ~20 mm) here.
  // Where two layers overlap in the projection (the sleeve over the torso's side near the
  // armpit) the depth test picks one, the bound takes both, and the reach is several
  // centimetres: those are the last few percent.
  double longest_edge = 0;
  for (size_t f = 0; f < s.shirt.triangles.size(); f += 3) {
    for (int c = 0; c < 3; ++c) {
      const float* a = &s.shirt.vertices[3 * s.shirt.triangles[f + size_t(c)]];
      const float* b = &s.shirt.vertices[3 * s.shirt.triangles[f + size_t((c + 1) % 3)]];
      longest_edge = std::max(longest_edge, double(std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2])));
    }
  }
  std::vector<double> clear_reach;
  for (size_t v = 0; v < nv; ++v) {
    if (clear[v]) clear_reach.push_back(reach[v]);
  }
  std::sort(clear_reach.begin(), clear_reach.end());
  const double p90 = clear_reach[clear_reach.size() * 9 / 10];
  const double facing = 2 * std::sqrt(2.0) * pixel + longest_edge;
  std::printf("reach of vertices clear of the silhouette: median %.1f mm, 90th percentile %.1f mm; "
              "2√2 pixels + the longest edge %.1f mm\n",
              1000 * clear_reach[clear_reach.size() / 2], 1000 * p90, 1000 * facing);
  EXPECT_LT(p90, facing);
  EXPECT_LT(sum / double(field.size()), 0.0005);
  EXPECT_LT(worst_clear, 0.003);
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


// A synthetic image: channel c of side s ramps over the columns, scaled so the largest
// |value| is 0.05; the bottom-right quarter of each side uncovered.
cloth::PixelImage ramp_image(uint32_t r) {
  cloth::PixelImage img;
  img.resolution = r;
  img.data.resize(6 * size_t(r) * r);
  img.mask.assign(2 * size_t(r) * r, 1);
  for (size_t ch = 0; ch < 6; ++ch) {
    for (uint32_t y = 0; y < r; ++y) {
      for (uint32_t x = 0; x < r; ++x) {
        const float t = (float(x) + 0.5f) / float(r) * 2.0f - 1.0f;
        img.data[(ch * r + y) * r + x] = 0.05f * t * (ch % 2 ? -1.0f : 1.0f);
      }
    }
  }
  for (uint32_t side = 0; side < 2; ++side) {
    for (uint32_t y = r / 2; y < r; ++y) {
      for (uint32_t x = r / 2; x < r; ++x) img.mask[(side * r + y) * r + x] = 0;
    }
  }
  return img;
}

bool white(const std::vector<uint8_t>& rgb, size_t pixel) {
  return rgb[3 * pixel] == 255 && rgb[3 * pixel + 1] == 255 && rgb[3 * pixel + 2] == 255;
}

TEST(PixelPreview, LegendSitsBelowTheUnchangedImages) {
  const uint32_t r = 64, zoom = 3, gap = 4;
  const cloth::PixelImage img = ramp_image(r);
  uint32_t w = 0, h = 0;
  const std::vector<uint8_t> rgb = cloth::render_pixel_preview(img, 0.0f, zoom, &w, &h, "m");
  ASSERT_EQ(rgb.size(), size_t(w) * h * 3);
  // The images keep their size and place; the legend adds rows below (about 44 rows of
  // text-scale pixels: side names, channel labels, bar, ticks, values).
  EXPECT_EQ(w, (2 * r + gap) * zoom);
  const uint32_t legend = h - r * zoom;
  EXPECT_GE(legend, 30u);
  EXPECT_LE(legend, 100u);
  // Image pixels: the value → byte mapping over ±(largest |value|), uncovered ones white.
  const uint32_t x = 5, y = 7;
  const float v = img.data[size_t(y) * r + x];
  const size_t o = size_t(y * zoom + 1) * w + x * zoom + 2;
  EXPECT_EQ(rgb[3 * o], uint8_t(127.5f + 127.5f * v / img.data[r - 1]));
  EXPECT_TRUE(white(rgb, size_t(r * zoom - 1) * w + (r - 1) * zoom));
  // The legend is drawn: dark text and ticks, and the x bar's ends are the colours of x
  // alone at ±range: (0, 127, 127) and (255, 127, 127).
  size_t ink = 0, x_low = 0, x_high = 0, non_white = 0;
  for (size_t p = size_t(r * zoom) * w; p < size_t(w) * h; ++p) {
    const uint8_t* c = &rgb[3 * p];
    non_white += !white(rgb, p);
    ink += c[0] == 40 && c[1] == 40 && c[2] == 40;
    x_low += c[0] < 4 && c[1] == 127 && c[2] == 127;
    x_high += c[0] > 251 && c[1] == 127 && c[2] == 127;
  }
  EXPECT_GT(non_white, size_t(w) * 5);  // three bars of 8 rows over most of a third each
  EXPECT_GT(ink, 300u);
  EXPECT_GT(x_low, 0u);
  EXPECT_GT(x_high, 0u);
  // Units are part of the legend (only the legend changes); range is the one asked for.
  uint32_t w2 = 0, h2 = 0;
  const std::vector<uint8_t> cm = cloth::render_pixel_preview(img, 0.0f, zoom, &w2, &h2, "cm");
  ASSERT_EQ(w2, w);
  ASSERT_EQ(h2, h);
  EXPECT_TRUE(std::equal(rgb.begin(), rgb.begin() + std::ptrdiff_t(size_t(r * zoom) * w * 3), cm.begin()));
  EXPECT_NE(rgb, cm);
  const std::vector<uint8_t> wide = cloth::render_pixel_preview(img, 0.5f, zoom, &w2, &h2, "m");
  EXPECT_NE(wide, rgb);
  // Tiny images: the canvas widens so the legend still fits.
  const std::vector<uint8_t> tiny = cloth::render_pixel_preview(ramp_image(4), 0.0f, 1, &w2, &h2, "m");
  EXPECT_GT(w2, (2 * 4 + gap) * 1);
  EXPECT_GT(h2, 4u);
  const std::filesystem::path png = std::filesystem::temp_directory_path() / "kdsm_pixel_preview_ramp.png";
  cloth::write_pixel_preview(png, img, 0.0f, zoom, "m");
  EXPECT_GT(std::filesystem::file_size(png), 100u);
}

// Pixels `text` sets on a white canvas, as a 0/1 bitmap.
std::vector<uint8_t> rendered(std::string_view text, int scale, int x = 1, int y = 1) {
  const uint32_t w = 80, h = 20;
  std::vector<uint8_t> rgb(size_t(w) * h * 3, 255);
  io::draw_text(rgb, w, h, x, y, text, {0, 0, 0}, scale);
  std::vector<uint8_t> set(size_t(w) * h);
  for (size_t p = 0; p < set.size(); ++p) set[p] = rgb[3 * p] == 0;
  return set;
}

size_t count(const std::vector<uint8_t>& bitmap) { return size_t(std::count(bitmap.begin(), bitmap.end(), 1)); }

TEST(BitmapFont, EveryGlyphDrawsAndDigitsDiffer) {
  const std::string glyphs = "0123456789.-+:=/(),%|abcdefghijklmnopqrstuvwxyz";
  for (const char c : glyphs) {
    EXPECT_TRUE(io::has_glyph(c)) << c;
    const std::vector<uint8_t> one = rendered(std::string_view(&c, 1), 1);
    EXPECT_GT(count(one), 1u) << "'" << c << "' draws nothing";
    EXPECT_LT(count(one), 35u) << c;
    EXPECT_EQ(count(rendered(std::string_view(&c, 1), 2)), 4 * count(one)) << c;
  }
  for (char a = '0'; a <= '9'; ++a) {
    for (char b = char(a + 1); b <= '9'; ++b) {
      EXPECT_NE(rendered(std::string_view(&a, 1), 1), rendered(std::string_view(&b, 1), 1)) << a << b;
    }
  }
  EXPECT_EQ(count(rendered(" ", 1)), 0u);
  // Unknown characters draw a 5×7 box: 20 pixels. A UTF-8 character is one box.
  EXPECT_FALSE(io::has_glyph('Q'));
  EXPECT_EQ(count(rendered("Q", 1)), 20u);
  EXPECT_EQ(count(rendered("\xc2\xb1", 1)), 20u);
  EXPECT_EQ(io::text_width("\xc2\xb1", 1), io::kGlyphWidth);
  EXPECT_EQ(io::text_width("-0.25", 2), (5 * io::kGlyphAdvance - 1) * 2);
  EXPECT_EQ(io::text_width("", 3), 0);
  // Characters advance: "11" is two 1s side by side; clipping at the edges is safe.
  EXPECT_EQ(count(rendered("11", 1)), 2 * count(rendered("1", 1)));
  EXPECT_LT(count(rendered("8", 1, -3, -3)), count(rendered("8", 1)));
  EXPECT_EQ(count(rendered("8", 1, 1000, 1000)), 0u);
}

}  // namespace
}  // namespace kdsm
