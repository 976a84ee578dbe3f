// The software mesh renderer (src/io/mesh_render.h): coverage against the analytic area, the
// fill rule along shared edges, the depth test, view orientation, framing, bad input, and a
// look at the mannequin.
#include <gtest/gtest.h>
#include <png.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>

#include "base/error.h"
#include "io/mesh_render.h"
#include "io/png.h"
#include "sample/mannequin.h"

namespace kdsm {
namespace {

using io::RenderMesh;
using io::RenderSettings;
using io::View;

constexpr std::array<uint8_t, 3> kWhite{255, 255, 255};

struct Image {
  uint32_t width = 0, height = 0;
  std::vector<uint8_t> rgb;
  std::array<uint8_t, 3> at(uint32_t x, uint32_t y) const {
    const size_t i = 3 * (size_t(y) * width + x);
    return {rgb[i], rgb[i + 1], rgb[i + 2]};
  }
  bool background(uint32_t x, uint32_t y) const { return at(x, y) == kWhite; }
};

Image render(std::span<const RenderMesh> meshes, View view, const RenderSettings& s) {
  Image im;
  im.rgb = io::render_meshes(meshes, view, s, &im.width, &im.height);
  EXPECT_EQ(im.rgb.size(), size_t(im.width) * im.height * 3);
  return im;
}

std::vector<uint32_t> coverage(std::span<const RenderMesh> meshes, const RenderSettings& s,
                               uint32_t* width, uint32_t* height) {
  return io::render_coverage(meshes, View::kFront, s, width, height);
}

// Signed area-style edge test in pixel space, for pixel centres clear of a triangle's edges.
double edge(const std::array<double, 3>& p, const std::array<double, 3>& q, double x, double y) {
  return (q[0] - p[0]) * (y - p[1]) - (q[1] - p[1]) * (x - p[0]);
}

TEST(MeshRender, BigTriangleCoversItsAnalyticArea) {
  const std::vector<float> v = {0.1f, -0.2f, 0.0f, 1.3f, 0.05f, 0.0f, 0.45f, 0.9f, 0.0f};
  const std::vector<uint32_t> t = {0, 1, 2};
  const RenderMesh mesh{v, t, {200, 40, 40}};
  for (uint32_t h : {64u, 257u, 512u}) {
    const RenderSettings s{h, 0.07};
    const Image im = render({&mesh, 1}, View::kFront, s);
    const io::RenderFrame f = io::render_frame({&mesh, 1}, View::kFront, s);
    ASSERT_EQ(f.width, im.width);
    const auto a = f.to_pixel({v[0], v[1], v[2]});
    const auto b = f.to_pixel({v[3], v[4], v[5]});
    const auto c = f.to_pixel({v[6], v[7], v[8]});
    const double area = std::abs(edge(a, b, c[0], c[1])) / 2;
    const double orient = edge(a, b, c[0], c[1]) > 0 ? 1 : -1;
    size_t covered = 0;
    for (uint32_t y = 0; y < im.height; ++y) {
      for (uint32_t x = 0; x < im.width; ++x) {
        const bool on = !im.background(x, y);
        covered += on;
        // Distance (pixels) of the centre inside each edge: clearly inside must be drawn,
        // clearly outside must not (0.01 px allows for the 1/256 px vertex snapping).
        const double px = x + 0.5, py = y + 0.5;
        const auto dist = [&](const auto& p, const auto& q) {
          return orient * edge(p, q, px, py) / std::hypot(q[0] - p[0], q[1] - p[1]);
        };
        const double inside = std::min({dist(a, b), dist(b, c), dist(c, a)});
        if (inside > 0.01) {
          EXPECT_TRUE(on) << x << "," << y;
        }
        if (inside < -0.01) {
          EXPECT_FALSE(on) << x << "," << y;
        }
      }
    }
    // Within a row's worth of pixels of the analytic area.
    EXPECT_NEAR(double(covered), area, double(im.width)) << "height " << h;
  }
}

// Pixel centres exactly on the shared edge: a diamond split along its vertical diagonal, which
// runs through the centres of column 50, and a square split along a diagonal through centres.
TEST(MeshRender, SharedEdgesThroughPixelCentresAreDrawnExactlyOnce) {
  // Bounds [0, 1]², height 100, no margin: pixel x = 100·X, y = 100 − 100·Y.
  const RenderSettings s{100, 0.0};
  const std::vector<float> diamond = {0.0f, 0.5f, 0, 0.505f, 0.0f, 0,
                                      1.0f, 0.5f, 0, 0.505f, 1.0f, 0};
  const std::vector<uint32_t> halves = {0, 1, 3, 1, 2, 3};
  const std::vector<float> square = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  const std::vector<uint32_t> diagonal = {0, 1, 2, 0, 2, 3};
  const std::vector<uint32_t> other_diagonal = {0, 1, 3, 1, 2, 3};

  for (const auto* tris : {&diagonal, &other_diagonal}) {
    const RenderMesh m{square, *tris};
    uint32_t w = 0, h = 0;
    const std::vector<uint32_t> n = coverage({&m, 1}, s, &w, &h);
    ASSERT_EQ(w, 100u);
    ASSERT_EQ(h, 100u);
    for (uint32_t c : n) ASSERT_EQ(c, 1u);  // the square fills the image, every centre once
  }

  const RenderMesh d{diamond, halves};
  uint32_t w = 0, h = 0;
  const std::vector<uint32_t> n = coverage({&d, 1}, s, &w, &h);
  ASSERT_EQ(w, 100u);
  for (uint32_t c : n) EXPECT_LE(c, 1u);
  for (uint32_t y = 0; y < h; ++y) EXPECT_EQ(n[size_t(y) * w + 50], 1u) << "row " << y;

  // By colours: the halves in two colours leave no background along the shared edge, and
  // the edge column goes wholly to one side.
  const std::vector<uint32_t> left = {0, 1, 3}, right = {1, 2, 3};
  const RenderMesh two[2] = {{diamond, left, {255, 0, 0}}, {diamond, right, {0, 0, 255}}};
  const Image im = render(two, View::kFront, s);
  int reds = 0, blues = 0;
  for (uint32_t y = 0; y < im.height; ++y) {
    ASSERT_FALSE(im.background(50, y)) << "row " << y;
    (im.at(50, y)[0] > 0 ? reds : blues) += 1;
  }
  EXPECT_TRUE(reds == 0 || blues == 0) << reds << " red, " << blues << " blue";
}

// A jittered grid over [0, 1]² (random diagonals and windings) fills the image exactly once.
TEST(MeshRender, TessellatedSquareCoversEveryPixelExactlyOnce) {
  for (uint32_t seed = 1; seed <= 6; ++seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> jitter(-0.3f, 0.3f);
    const int n = 7 + int(seed) * 3;  // cells per side: 10 … 25
    std::vector<float> v;
    for (int j = 0; j <= n; ++j) {
      for (int i = 0; i <= n; ++i) {
        const bool inner_i = i > 0 && i<n, inner_j = j> 0 && j < n;
        v.push_back((float(i) + (inner_i ? jitter(rng) : 0)) / float(n));
        v.push_back((float(j) + (inner_j ? jitter(rng) : 0)) / float(n));
        v.push_back(0.01f * jitter(rng));
      }
    }
    std::vector<uint32_t> t;
    std::bernoulli_distribution coin;
    auto id = [&](int i, int j) { return uint32_t(j * (n + 1) + i); };
    auto tri = [&](uint32_t a, uint32_t b, uint32_t c) {
      if (coin(rng)) std::swap(b, c);
      t.insert(t.end(), {a, b, c});
    };
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) {
        if (coin(rng)) {
          tri(id(i, j), id(i + 1, j), id(i + 1, j + 1));
          tri(id(i, j), id(i + 1, j + 1), id(i, j + 1));
        } else {
          tri(id(i, j), id(i + 1, j), id(i, j + 1));
          tri(id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
        }
      }
    }
    const RenderMesh m{v, t};
    for (uint32_t height : {97u, 128u}) {
      uint32_t w = 0, h = 0;
      const std::vector<uint32_t> cov = coverage({&m, 1}, RenderSettings{height, 0.0}, &w, &h);
      ASSERT_EQ(w, height);
      size_t wrong = 0;
      for (uint32_t c : cov) wrong += c != 1;
      EXPECT_EQ(wrong, 0u) << "seed " << seed << ", height " << height;
    }
  }
}

// Two squares, the one at z = 0.5 overlapping the one at z = 0: the nearer wins whichever is
// drawn first, and from the back the other does.
TEST(MeshRender, NearerSurfaceOccludesWhicheverIsDrawnFirst) {
  const std::vector<float> far = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  const std::vector<float> near = {0.5f, 0, 0.5f, 1.5f, 0, 0.5f, 1.5f, 1, 0.5f, 0.5f, 1, 0.5f};
  const std::vector<uint32_t> quad = {0, 1, 2, 0, 2, 3};
  const RenderMesh red{far, quad, {255, 0, 0}}, blue{near, quad, {0, 0, 255}};
  const RenderSettings s{100, 0.0};
  // Bounds [0, 1.5] × [0, 1]: the overlap X ∈ [0.5, 1] is columns [50, 100) of 150.
  for (int order = 0; order < 2; ++order) {
    const RenderMesh meshes[2] = {order ? blue : red, order ? red : blue};
    const Image front = render(meshes, View::kFront, s);
    const Image back = render(meshes, View::kBack, s);
    ASSERT_EQ(front.width, 150u);
    for (uint32_t y = 0; y < 100; ++y) {
      for (uint32_t x = 51; x < 99; ++x) {
        ASSERT_EQ(front.at(x, y)[2], 255) << "front " << x << "," << y << " order " << order;
        ASSERT_EQ(back.at(149 - x, y)[0], 255) << "back " << x << "," << y << " order " << order;
      }
    }
  }
  // Depth interpolated per pixel: planes z = X and z = 1 − X cross at X = ½.
  const std::vector<float> rising = {0, 0, 0, 1, 0, 1, 1, 1, 1, 0, 1, 0};
  const std::vector<float> falling = {0, 0, 1, 1, 0, 0, 1, 1, 0, 0, 1, 1};
  const RenderMesh crossing[2] = {{rising, quad, {255, 0, 0}}, {falling, quad, {0, 0, 255}}};
  const Image im = render(crossing, View::kFront, s);
  ASSERT_EQ(im.width, 100u);
  for (uint32_t y = 0; y < 100; ++y) {
    for (uint32_t x = 0; x < 100; ++x) {
      if (x == 49 || x == 50) continue;  // the crossing itself
      ASSERT_EQ(im.at(x, y)[0] > 0, x > 50) << x << "," << y;
    }
  }
}

// A single-layer sheet z = f(x, y): the back view is the front view mirrored left to right.
TEST(MeshRender, BackViewMirrorsTheFrontView) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> jitter(-0.3f, 0.3f);
  const int n = 23;
  std::vector<float> v;
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) {
      const float x = (float(i) + jitter(rng)) / float(n) * 1.3f,
                  y = (float(j) + jitter(rng)) / float(n);
      v.insert(v.end(), {x, y, 0.2f * std::sin(5 * x) * std::cos(3 * y)});
    }
  }
  std::vector<uint32_t> t;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const uint32_t a = uint32_t(j * (n + 1) + i);
      t.insert(t.end(),
               {a, a + 1, a + uint32_t(n) + 2, a, a + uint32_t(n) + 2, a + uint32_t(n) + 1});
    }
  }
  const RenderMesh m{v, t, {90, 160, 220}};
  const RenderSettings s{256, 0.05};
  const Image front = render({&m, 1}, View::kFront, s);
  const Image back = render({&m, 1}, View::kBack, s);
  ASSERT_EQ(front.width, back.width);
  size_t covered = 0, differ = 0;
  for (uint32_t y = 0; y < front.height; ++y) {
    for (uint32_t x = 0; x < front.width; ++x) {
      covered += !front.background(x, y);
      differ += front.at(x, y) != back.at(front.width - 1 - x, y);
    }
  }
  EXPECT_GT(covered, size_t(front.width) * front.height / 2);
  // Only pixel centres exactly on an edge may differ: the top-left rule is not symmetric
  // under a mirror, so they go to the triangle on the other side, of another shade.
  EXPECT_LE(differ, covered / 500) << differ << " of " << covered;
}

// Where the character's left (+X) and front (+Z) land in each view.
TEST(MeshRender, ViewsShowTheSidesWhereExpected) {
  // A 1 m cube's faces: +X red, +Z blue, others grey; image-right half tells the side.
  const std::vector<float> v = {-0.5f, -0.5f, -0.5f, 0.5f,  -0.5f, -0.5f, 0.5f, 0.5f,
                                -0.5f, -0.5f, 0.5f,  -0.5f, -0.5f, -0.5f, 0.5f, 0.5f,
                                -0.5f, 0.5f,  0.5f,  0.5f,  0.5f,  -0.5f, 0.5f, 0.5f};
  // A marker cube for +X: small box at x ∈ [0.5, 0.7]; for +Z at z ∈ [0.5, 0.7].
  auto box = [](float x0, float x1, float z0, float z1) {
    return std::vector<float>{x0, -0.1f, z0, x1, -0.1f, z0, x1, 0.1f, z0, x0, 0.1f, z0,
                              x0, -0.1f, z1, x1, -0.1f, z1, x1, 0.1f, z1, x0, 0.1f, z1};
  };
  const std::vector<uint32_t> cube = {0, 1, 2, 0, 2, 3, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                                      3, 2, 6, 3, 6, 7, 1, 2, 6, 1, 6, 5, 0, 3, 7, 0, 7, 4};
  const std::vector<float> left_marker = box(0.5f, 0.9f, -0.1f, 0.1f);   // at +X
  const std::vector<float> front_marker = box(-0.1f, 0.1f, 0.5f, 0.9f);  // at +Z
  const RenderMesh meshes[3] = {{v, cube, {128, 128, 128}},
                                {left_marker, cube, {255, 0, 0}},
                                {front_marker, cube, {0, 0, 255}}};
  const RenderSettings s{200, 0.05};
  // Pure red (ch 0) or blue (ch 2) pixels: their mean column over the width, −1 if none.
  auto column_of = [](const Image& im, int ch) {
    double sum = 0;
    size_t n = 0;
    for (uint32_t y = 0; y < im.height; ++y) {
      for (uint32_t x = 0; x < im.width; ++x) {
        const auto c = im.at(x, y);
        if (c[size_t(ch)] > 60 && c[size_t(2 - ch)] == 0 && c[1] == 0) sum += x, ++n;
      }
    }
    return n ? sum / double(n) / im.width : -1.0;
  };
  const Image front = render(meshes, View::kFront, s), back = render(meshes, View::kBack, s);
  const Image left = render(meshes, View::kLeft, s), right = render(meshes, View::kRight, s);
  EXPECT_GT(column_of(front, 0), 0.75);          // its left on the image's right
  EXPECT_NEAR(column_of(front, 2), 0.36, 0.05);  // its front faces the camera
  EXPECT_LT(column_of(back, 0), 0.25);
  EXPECT_EQ(column_of(back, 2), -1);
  EXPECT_LT(column_of(left, 2), 0.25);  // from its left side, its front is on the image's left
  EXPECT_NEAR(column_of(left, 0), 0.64, 0.05);
  EXPECT_GT(column_of(right, 2), 0.75);
  EXPECT_EQ(column_of(right, 0), -1);
}

TEST(MeshRender, FramingHoldsEveryVertexAndSharesTheScale) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> unit(-1, 1);
  for (int trial = 0; trial < 20; ++trial) {
    const float sx = std::exp(2 * unit(rng)), sy = std::exp(2 * unit(rng)),
                sz = std::exp(unit(rng));
    const float ox = 3 * unit(rng), oy = 3 * unit(rng), oz = 3 * unit(rng);
    std::vector<float> a, b;
    for (int i = 0; i < 50; ++i)
      a.insert(a.end(), {ox + sx * unit(rng), oy + sy * unit(rng), oz + sz * unit(rng)});
    for (int i = 0; i < 30; ++i)
      b.insert(b.end(), {ox + 2 * sx * unit(rng), oy + sy * unit(rng), oz});
    std::vector<uint32_t> t;
    for (uint32_t i = 0; i + 2 < 30; ++i) t.insert(t.end(), {i, i + 1, i + 2});
    const RenderMesh meshes[2] = {{a, t}, {b, t}};
    const RenderSettings s{uint32_t(64 + trial * 37), 0.03 * (trial % 5)};
    double scale = 0;
    for (View view : {View::kFront, View::kBack, View::kLeft, View::kRight}) {
      const io::RenderFrame f = io::render_frame(meshes, view, s);
      if (scale == 0) scale = f.scale;
      EXPECT_DOUBLE_EQ(f.scale, scale);
      EXPECT_EQ(f.height, s.height);
      EXPECT_LE(f.width, 4 * s.height + 1);
      const double m = s.margin * s.height, eps = 1e-6 * s.height;
      for (const auto* vs : {&a, &b}) {
        for (size_t i = 0; i < vs->size(); i += 3) {
          const auto p = f.to_pixel({(*vs)[i], (*vs)[i + 1], (*vs)[i + 2]});
          EXPECT_GE(p[0], m - eps);
          EXPECT_LE(p[0], f.width - m + eps);
          EXPECT_GE(p[1], m - eps);
          EXPECT_LE(p[1], f.height - m + eps);
        }
      }
      uint32_t w = 0, h = 0;
      EXPECT_EQ(io::render_meshes(meshes, view, s, &w, &h).size(), size_t(f.width) * f.height * 3);
      EXPECT_EQ(w, f.width);
    }
  }
  // Nothing to draw: a background square.
  uint32_t w = 0, h = 0;
  const std::vector<uint8_t> empty =
      io::render_meshes({}, View::kFront, RenderSettings{32}, &w, &h);
  EXPECT_EQ(w, 32u);
  EXPECT_EQ(h, 32u);
  for (uint8_t c : empty) EXPECT_EQ(c, 255);
}

TEST(MeshRender, VertexColoursAreInterpolated) {
  const std::vector<float> v = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const std::vector<uint32_t> t = {0, 1, 2};
  const std::vector<float> c = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  const RenderMesh m{v, t, {0, 0, 0}, c};
  const Image im = render({&m, 1}, View::kFront, RenderSettings{100, 0.0});
  // Facing the camera: fully lit (ambient + diffuse = 1).
  EXPECT_GT(im.at(1, 98)[0], 245);   // near vertex 0 (bottom left)
  EXPECT_GT(im.at(97, 98)[1], 240);  // near vertex 1 (bottom right)
  EXPECT_GT(im.at(1, 2)[2], 240);    // near vertex 2 (top left)
  const auto mid = im.at(33, 66);    // the centroid: a third of each
  for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(mid[size_t(ch)], 85, 4);
}

TEST(MeshRender, ColourMapIsViridisLike) {
  const std::vector<float> values = {-1, 0, 0.5f, 1, 2, NAN};
  const std::vector<float> c = io::colour_map(values, 0, 1);
  ASSERT_EQ(c.size(), 18u);
  auto rgb = [&](size_t i) { return std::array<float, 3>{c[3 * i], c[3 * i + 1], c[3 * i + 2]}; };
  EXPECT_EQ(rgb(0), rgb(1));  // clamped
  EXPECT_EQ(rgb(4), rgb(3));
  EXPECT_NEAR(rgb(1)[0], 0.267, 1e-3);  // dark purple …
  EXPECT_NEAR(rgb(3)[1], 0.906, 1e-3);  // … to yellow
  EXPECT_NEAR(rgb(2)[1], 0.567, 1e-3);  // viridis(0.5), teal
  EXPECT_EQ(rgb(5), (std::array<float, 3>{0.5f, 0.5f, 0.5f}));
  // Lightness (here: green) rises monotonically.
  std::vector<float> ramp(101);
  for (int i = 0; i <= 100; ++i) ramp[size_t(i)] = float(i);
  const std::vector<float> r = io::colour_map(ramp, 0, 100);
  for (size_t i = 1; i <= 100; ++i) EXPECT_GT(r[3 * i + 1], r[3 * i - 2]) << i;
  EXPECT_EQ(io::colour_map(values, 2, 2).size(), 18u);
}

void expect_input_error(const std::function<void()>& f) {
  try {
    f();
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.stage(), "render");
    EXPECT_EQ(e.kind(), ErrorKind::kInput);
  }
}

TEST(MeshRender, RejectsBadInput) {
  const std::vector<float> v = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const std::vector<uint32_t> t = {0, 1, 2};
  uint32_t w = 0, h = 0;
  auto draw = [&](const RenderMesh& m, RenderSettings s = {}) {
    return [m, s, &w, &h] { io::render_meshes({&m, 1}, View::kFront, s, &w, &h); };
  };
  const std::vector<uint32_t> out_of_range = {0, 1, 3};
  expect_input_error(draw({v, out_of_range}));
  std::vector<float> nan = v, inf = v;
  nan[4] = NAN;
  inf[8] = -INFINITY;
  expect_input_error(draw({nan, t}));
  expect_input_error(draw({inf, t}));
  expect_input_error(draw({std::span(v).first(8), {}}));
  expect_input_error(draw({v, std::span(t).first(2)}));
  const std::vector<float> short_colours = {1, 0, 0};
  expect_input_error(draw({v, t, {}, short_colours}));
  expect_input_error(draw({v, t}, RenderSettings{0}));
  expect_input_error(draw({v, t}, RenderSettings{64, 0.5}));
  expect_input_error(draw({v, t}, RenderSettings{64, -0.1}));
  const RenderMesh ok{v, t};
  expect_input_error([&] {
    io::render_coverage({&ok, 1}, View::kFront, RenderSettings{0}, &w, &h);
  });
  expect_input_error([&] {
    io::write_render_png(std::filesystem::path(testing::TempDir()) / "none.png", {&ok, 1}, {}, {});
  });
  expect_input_error([&] { io::colour_map(v, 1, 0); });
  expect_input_error([&] { io::colour_map(v, 0, NAN); });
}

// write_png against libpng's own reader: fresh seeded random pixels (every byte value,
// odd sizes) come back exactly; a size that disagrees with the data is refused.
TEST(Png, LibpngReadsBackEveryPixel) {
  std::mt19937 rng(17);
  for (const auto [w, h] : {std::pair<uint32_t, uint32_t>{1, 1}, {37, 5}, {256, 129}}) {
    std::vector<uint8_t> rgb(size_t(w) * h * 3);
    for (uint8_t& b : rgb) b = uint8_t(rng());
    const std::filesystem::path path = std::filesystem::path(testing::TempDir()) / "kdsm_png_roundtrip.png";
    io::write_png(path, w, h, rgb);
    png_image image{};
    image.version = PNG_IMAGE_VERSION;
    ASSERT_TRUE(png_image_begin_read_from_file(&image, path.c_str())) << image.message;
    EXPECT_EQ(image.width, w);
    EXPECT_EQ(image.height, h);
    image.format = PNG_FORMAT_RGB;
    std::vector<uint8_t> back(PNG_IMAGE_SIZE(image), 0xAB);
    ASSERT_EQ(back.size(), rgb.size());
    ASSERT_TRUE(png_image_finish_read(&image, nullptr, back.data(), 0, nullptr)) << image.message;
    EXPECT_EQ(back, rgb) << w << "×" << h;
    std::filesystem::remove(path);
  }
  const std::vector<uint8_t> two(6);
  EXPECT_THROW(io::write_png(std::filesystem::path(testing::TempDir()) / "x.png", 3, 1, two), Error);
}

uint32_t be32(const std::string& s, size_t at) {
  uint32_t v = 0;
  for (size_t i = 0; i < 4; ++i) v = v << 8 | uint8_t(s[at + i]);
  return v;
}

// The mannequin, front and left: the silhouette fills the framed height, the T-pose is wider
// than deep, and a 150k-triangle body renders quickly (timing printed, not asserted). With
// KDSM_TEST_RENDER_DIR set, the PNG is kept there to look at.
TEST(MeshRender, MannequinFrontAndLeft) {
  const body::Body body = sample::make_mannequin();
  const RenderMesh m{body.mesh.vertices, body.mesh.triangles, {205, 180, 150}};
  const RenderSettings s{512, 0.05};
  const auto t0 = std::chrono::steady_clock::now();
  const Image front = render({&m, 1}, View::kFront, s);
  const auto t1 = std::chrono::steady_clock::now();
  const Image left = render({&m, 1}, View::kLeft, s);
  std::printf("mannequin: %zu triangles, front %u×%u in %.1f ms\n", body.mesh.num_triangles(),
              front.width, front.height,
              std::chrono::duration<double, std::milli>(t1 - t0).count());
  EXPECT_GT(front.width, 2 * left.width);
  for (const Image* im : {&front, &left}) {
    uint32_t top = im->height, bottom = 0;
    size_t shaded = 0;
    for (uint32_t y = 0; y < im->height; ++y) {
      for (uint32_t x = 0; x < im->width; ++x) {
        if (im->background(x, y)) continue;
        top = std::min(top, y);
        bottom = std::max(bottom, y);
        shaded += im->at(x, y)[0] < 150;  // turned away from the light: darker
      }
    }
    EXPECT_LE(top, 27u);  // margin 25.6 px
    EXPECT_GE(bottom, 485u);
    EXPECT_GT(shaded, 0u);
  }
  const char* keep = std::getenv("KDSM_TEST_RENDER_DIR");
  const auto path =
      std::filesystem::path(keep ? keep : testing::TempDir()) / "kdsm_mannequin_render.png";
  const View views[2] = {View::kFront, View::kLeft};
  io::write_render_png(path, {&m, 1}, views, s);
  std::ifstream in(path, std::ios::binary);
  const std::string png((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(png.size(), 33u);
  EXPECT_EQ(be32(png, 16), front.width + left.width);  // IHDR width, height
  EXPECT_EQ(be32(png, 20), 512u);
  if (!keep) std::filesystem::remove(path);
}

}  // namespace
}  // namespace kdsm
