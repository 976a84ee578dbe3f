#include "io/mesh_render.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "base/error.h"
#include "io/png.h"

// Half-space rasterisation with integer edge functions (Pineda, "A Parallel Algorithm for
// Polygon Rasterization", SIGGRAPH 1988) on vertices snapped to 1/256 pixel, so the edge
// function of a shared edge is exactly the negation in the neighbouring triangle and the
// top-left rule assigns every pixel centre on it to exactly one side.

namespace kdsm::io {
namespace {

constexpr int64_t kSubPixel = 256;  // fixed-point steps per pixel
constexpr double kMaxAspect = 4;    // X or Z extent at most this many times Y before it rules
constexpr float kAmbient = 0.2f, kDiffuse = 0.8f;

[[noreturn]] void bad_input(const std::string& message) {
  throw Error("render", ErrorKind::kInput, message);
}

// Screen axes of a view: u right, v up (always Y), d towards the camera.
struct Axes {
  int u_axis, d_axis;
  double u_sign, d_sign;
};
Axes axes_of(View view) {
  switch (view) {
    case View::kFront:
      return {0, 2, 1, 1};
    case View::kBack:
      return {0, 2, -1, -1};
    case View::kLeft:
      return {2, 0, -1, 1};
    case View::kRight:
      return {2, 0, 1, -1};
  }
  return {0, 2, 1, 1};
}

void validate(std::span<const RenderMesh> meshes, const RenderSettings& settings) {
  if (settings.height == 0) bad_input("render height is 0");
  if (!(settings.margin >= 0 && settings.margin < 0.5)) {
    bad_input("render margin " + std::to_string(settings.margin) + " is outside [0, 0.5)");
  }
  for (size_t m = 0; m < meshes.size(); ++m) {
    const RenderMesh& mesh = meshes[m];
    const std::string name = "mesh " + std::to_string(m) + ": ";
    if (mesh.vertices.size() % 3 != 0) bad_input(name + "vertex array is not #V×3");
    if (mesh.triangles.size() % 3 != 0) bad_input(name + "triangle array is not #F×3");
    if (!mesh.vertex_colours.empty() && mesh.vertex_colours.size() != mesh.vertices.size()) {
      bad_input(name + "vertex_colours is not #V×3");
    }
    for (size_t i = 0; i < mesh.vertices.size(); ++i) {
      if (!std::isfinite(mesh.vertices[i])) {
        bad_input(name + "vertex " + std::to_string(i / 3) + " is not finite");
      }
    }
    for (size_t i = 0; i < mesh.vertex_colours.size(); ++i) {
      if (!std::isfinite(mesh.vertex_colours[i])) {
        bad_input(name + "colour of vertex " + std::to_string(i / 3) + " is not finite");
      }
    }
    const size_t nv = mesh.vertices.size() / 3;
    for (size_t i = 0; i < mesh.triangles.size(); ++i) {
      if (mesh.triangles[i] >= nv) {
        bad_input(name + "triangle " + std::to_string(i / 3) + " has vertex index " +
                  std::to_string(mesh.triangles[i]) + " ≥ #V = " + std::to_string(nv));
      }
    }
  }
}

// A vertex in fixed-point pixel coordinates (x right, y down) with its depth.
struct Projected {
  int64_t x, y;
  float d;
};

std::vector<Projected> project(const RenderFrame& frame, std::span<const float> vertices) {
  std::vector<Projected> out(vertices.size() / 3);
  for (size_t v = 0; v < out.size(); ++v) {
    const auto p = frame.to_pixel({vertices[3 * v], vertices[3 * v + 1], vertices[3 * v + 2]});
    out[v] = {std::llround(p[0] * kSubPixel), std::llround(p[1] * kSubPixel), float(p[2])};
  }
  return out;
}

int64_t orient(const Projected& p, const Projected& q, int64_t rx, int64_t ry) {
  return (q.x - p.x) * (ry - p.y) - (q.y - p.y) * (rx - p.x);
}

// Top-left rule for a triangle of positive orient() (clockwise on a y-down screen): an edge
// p→q is a left edge when it goes up, a top edge when horizontal going right. Pixel centres
// exactly on other edges belong to the neighbour, for which the edge runs q→p.
int64_t fill_bias(const Projected& p, const Projected& q) {
  const int64_t dy = q.y - p.y, dx = q.x - p.x;
  return (dy < 0 || (dy == 0 && dx > 0)) ? 0 : -1;
}

int64_t floor_div(int64_t a, int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

// Calls fragment(pixel index, l0, l1, l2) for every pixel centre the triangle covers, with
// its barycentric coordinates. Either winding; degenerate triangles cover nothing.
template <class Fragment>
void rasterise(Projected a, Projected b, Projected c, uint32_t width, uint32_t height,
               Fragment&& fragment) {
  int64_t area = orient(a, b, c.x, c.y);
  if (area == 0) return;
  bool swapped = false;
  if (area < 0) {
    std::swap(b, c);
    area = -area;
    swapped = true;
  }
  // Pixel i's centre is at i·256 + 128: the columns whose centres lie within the bounds.
  constexpr int64_t kHalf = kSubPixel / 2;
  const int64_t x0 =
      std::max<int64_t>(0, floor_div(std::min({a.x, b.x, c.x}) - kHalf + kSubPixel - 1, kSubPixel));
  const int64_t x1 = std::min<int64_t>(int64_t(width) - 1,
                                       floor_div(std::max({a.x, b.x, c.x}) - kHalf, kSubPixel));
  const int64_t y0 =
      std::max<int64_t>(0, floor_div(std::min({a.y, b.y, c.y}) - kHalf + kSubPixel - 1, kSubPixel));
  const int64_t y1 = std::min<int64_t>(int64_t(height) - 1,
                                       floor_div(std::max({a.y, b.y, c.y}) - kHalf, kSubPixel));
  if (x0 > x1 || y0 > y1) return;

  // w0 is the edge opposite a (b→c), w1 opposite b (c→a), w2 opposite c (a→b).
  const int64_t px = x0 * kSubPixel + kHalf, py = y0 * kSubPixel + kHalf;
  int64_t row0 = orient(b, c, px, py) + fill_bias(b, c);
  int64_t row1 = orient(c, a, px, py) + fill_bias(c, a);
  int64_t row2 = orient(a, b, px, py) + fill_bias(a, b);
  const int64_t step_x0 = -(c.y - b.y) * kSubPixel, step_y0 = (c.x - b.x) * kSubPixel;
  const int64_t step_x1 = -(a.y - c.y) * kSubPixel, step_y1 = (a.x - c.x) * kSubPixel;
  const int64_t step_x2 = -(b.y - a.y) * kSubPixel, step_y2 = (b.x - a.x) * kSubPixel;
  const float inv_area = 1.0f / float(area);
  // Undo the bias for the barycentrics; order them as the caller's vertices.
  const int64_t bias0 = fill_bias(b, c), bias1 = fill_bias(c, a), bias2 = fill_bias(a, b);

  for (int64_t y = y0; y <= y1; ++y) {
    int64_t w0 = row0, w1 = row1, w2 = row2;
    const size_t row = size_t(y) * width;
    for (int64_t x = x0; x <= x1; ++x) {
      if ((w0 | w1 | w2) >= 0) {
        const float l0 = float(w0 - bias0) * inv_area;
        const float l1 = float(w1 - bias1) * inv_area;
        const float l2 = float(w2 - bias2) * inv_area;
        if (swapped) {
          fragment(row + size_t(x), l0, l2, l1);
        } else {
          fragment(row + size_t(x), l0, l1, l2);
        }
      }
      w0 += step_x0;
      w1 += step_x1;
      w2 += step_x2;
    }
    row0 += step_y0;
    row1 += step_y1;
    row2 += step_y2;
  }
}

uint8_t to_byte(float v) { return uint8_t(std::clamp(v, 0.0f, 255.0f) + 0.5f); }

}  // namespace

std::array<double, 3> RenderFrame::to_pixel(const std::array<float, 3>& p) const {
  const Axes ax = axes_of(view);
  const double u = ax.u_sign * p[size_t(ax.u_axis)];
  const double d = ax.d_sign * p[size_t(ax.d_axis)];
  return {(u - centre_u) * scale + 0.5 * width, (centre_v - p[1]) * scale + 0.5 * height, d};
}

RenderFrame render_frame(std::span<const RenderMesh> meshes, View view,
                         const RenderSettings& settings) {
  validate(meshes, settings);
  std::array<double, 3> lo{}, hi{};
  lo.fill(std::numeric_limits<double>::infinity());
  hi.fill(-std::numeric_limits<double>::infinity());
  for (const RenderMesh& mesh : meshes) {
    for (size_t i = 0; i < mesh.vertices.size(); ++i) {
      lo[i % 3] = std::min(lo[i % 3], double(mesh.vertices[i]));
      hi[i % 3] = std::max(hi[i % 3], double(mesh.vertices[i]));
    }
  }
  if (lo[0] > hi[0]) lo = {-0.5, -0.5, -0.5}, hi = {0.5, 0.5, 0.5};  // nothing: a 1 m box

  const Axes ax = axes_of(view);
  const double ext_u = hi[size_t(ax.u_axis)] - lo[size_t(ax.u_axis)];
  double ext = std::max(hi[1] - lo[1], std::max(hi[0] - lo[0], hi[2] - lo[2]) / kMaxAspect);
  if (!(ext > 0)) ext = 1;  // a single point

  RenderFrame f;
  f.view = view;
  f.height = settings.height;
  f.scale = settings.height * (1 - 2 * settings.margin) / ext;
  const double width = ext_u * f.scale + 2 * settings.margin * settings.height;
  f.width = std::max<uint32_t>(1, uint32_t(std::ceil(width)));
  f.centre_u = ax.u_sign * 0.5 * (lo[size_t(ax.u_axis)] + hi[size_t(ax.u_axis)]);
  f.centre_v = 0.5 * (lo[1] + hi[1]);
  return f;
}

std::vector<uint8_t> render_meshes(std::span<const RenderMesh> meshes, View view,
                                   const RenderSettings& settings, uint32_t* width,
                                   uint32_t* height) {
  const RenderFrame frame = render_frame(meshes, view, settings);
  const size_t pixels = size_t(frame.width) * frame.height;
  std::vector<uint8_t> rgb(pixels * 3);
  for (size_t i = 0; i < pixels; ++i) {
    std::copy(settings.background.begin(), settings.background.end(), rgb.begin() + 3 * i);
  }
  std::vector<float> depth(pixels, -std::numeric_limits<float>::infinity());
  const Axes ax = axes_of(view);
  const auto d_axis = size_t(ax.d_axis);

  for (const RenderMesh& mesh : meshes) {
    const std::vector<Projected> pv = project(frame, mesh.vertices);
    const float* x = mesh.vertices.data();
    const float* vc = mesh.vertex_colours.empty() ? nullptr : mesh.vertex_colours.data();
    for (size_t f = 0; f + 2 < mesh.triangles.size(); f += 3) {
      const uint32_t i0 = mesh.triangles[f], i1 = mesh.triangles[f + 1], i2 = mesh.triangles[f + 2];
      // Flat normal in the model frame; the head light shines along the view axis, so
      // Lambert's cosine is the normal's view-axis component, either side lit.
      const double e1[3] = {x[3 * i1] - x[3 * i0], x[3 * i1 + 1] - x[3 * i0 + 1],
                            x[3 * i1 + 2] - x[3 * i0 + 2]};
      const double e2[3] = {x[3 * i2] - x[3 * i0], x[3 * i2 + 1] - x[3 * i0 + 1],
                            x[3 * i2 + 2] - x[3 * i0 + 2]};
      const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                           e1[0] * e2[1] - e1[1] * e2[0]};
      const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
      const float light = kAmbient + kDiffuse * (len > 0 ? float(std::abs(n[d_axis]) / len) : 0.0f);
      const Projected &a = pv[i0], &b = pv[i1], &c = pv[i2];
      if (vc == nullptr) {
        const uint8_t shaded[3] = {to_byte(mesh.colour[0] * light), to_byte(mesh.colour[1] * light),
                                   to_byte(mesh.colour[2] * light)};
        rasterise(a, b, c, frame.width, frame.height, [&](size_t p, float l0, float l1, float l2) {
          const float d = l0 * a.d + l1 * b.d + l2 * c.d;
          if (d <= depth[p]) return;
          depth[p] = d;
          std::copy(shaded, shaded + 3, rgb.begin() + 3 * p);
        });
      } else {
        const float* c0 = vc + 3 * i0;
        const float* c1 = vc + 3 * i1;
        const float* c2 = vc + 3 * i2;
        const float k = 255 * light;
        rasterise(a, b, c, frame.width, frame.height, [&](size_t p, float l0, float l1, float l2) {
          const float d = l0 * a.d + l1 * b.d + l2 * c.d;
          if (d <= depth[p]) return;
          depth[p] = d;
          for (int ch = 0; ch < 3; ++ch) {
            const float v = std::clamp(l0 * c0[ch] + l1 * c1[ch] + l2 * c2[ch], 0.0f, 1.0f);
            rgb[3 * p + size_t(ch)] = to_byte(v * k);
          }
        });
      }
    }
  }
  *width = frame.width;
  *height = frame.height;
  return rgb;
}

std::vector<uint32_t> render_coverage(std::span<const RenderMesh> meshes, View view,
                                      const RenderSettings& settings, uint32_t* width,
                                      uint32_t* height) {
  const RenderFrame frame = render_frame(meshes, view, settings);
  std::vector<uint32_t> count(size_t(frame.width) * frame.height, 0);
  for (const RenderMesh& mesh : meshes) {
    const std::vector<Projected> pv = project(frame, mesh.vertices);
    for (size_t f = 0; f + 2 < mesh.triangles.size(); f += 3) {
      rasterise(pv[mesh.triangles[f]], pv[mesh.triangles[f + 1]], pv[mesh.triangles[f + 2]],
                frame.width, frame.height, [&](size_t p, float, float, float) { ++count[p]; });
    }
  }
  *width = frame.width;
  *height = frame.height;
  return count;
}

void write_render_png(const std::filesystem::path& path, std::span<const RenderMesh> meshes,
                      std::span<const View> views, const RenderSettings& settings) {
  if (views.empty()) bad_input(path.string() + ": no views to render");
  std::vector<std::vector<uint8_t>> images;
  std::vector<uint32_t> widths;
  uint32_t total = 0, h = 0;
  for (View view : views) {
    uint32_t w = 0;
    images.push_back(render_meshes(meshes, view, settings, &w, &h));
    widths.push_back(w);
    total += w;
  }
  std::vector<uint8_t> rgb(size_t(total) * h * 3);
  for (uint32_t y = 0; y < h; ++y) {
    size_t out = size_t(y) * total * 3;
    for (size_t i = 0; i < images.size(); ++i) {
      const size_t row = size_t(widths[i]) * 3;
      std::copy_n(images[i].begin() + std::ptrdiff_t(y * row), row,
                  rgb.begin() + std::ptrdiff_t(out));
      out += row;
    }
  }
  write_png(path, total, h, rgb);
}

std::vector<float> colour_map(std::span<const float> values, float lo, float hi) {
  if (!std::isfinite(lo) || !std::isfinite(hi) || lo > hi) {
    bad_input("colour map range [" + std::to_string(lo) + ", " + std::to_string(hi) +
              "] is not finite and ordered");
  }
  // matplotlib's viridis (van der Walt & Smith 2015) at t = 0, 0.1, …, 1.
  static constexpr float kViridis[11][3] = {
      {0.267004f, 0.004874f, 0.329415f}, {0.282623f, 0.140926f, 0.457517f},
      {0.253935f, 0.265254f, 0.529983f}, {0.206756f, 0.371758f, 0.553117f},
      {0.163625f, 0.471133f, 0.558148f}, {0.127568f, 0.566949f, 0.550556f},
      {0.134692f, 0.658636f, 0.517649f}, {0.266941f, 0.748751f, 0.440573f},
      {0.477504f, 0.821444f, 0.318195f}, {0.741388f, 0.873449f, 0.149561f},
      {0.993248f, 0.906157f, 0.143936f}};
  std::vector<float> out(values.size() * 3);
  const double range = double(hi) - double(lo);
  for (size_t v = 0; v < values.size(); ++v) {
    float* o = &out[3 * v];
    if (std::isnan(values[v])) {
      o[0] = o[1] = o[2] = 0.5f;
      continue;
    }
    const double t = range > 0 ? std::clamp((double(values[v]) - lo) / range, 0.0, 1.0) : 0.0;
    const double s = t * 10;
    const int i = std::min(9, int(s));
    const float f = float(s - i);
    for (int ch = 0; ch < 3; ++ch) {
      o[ch] = kViridis[i][ch] + f * (kViridis[i + 1][ch] - kViridis[i][ch]);
    }
  }
  return out;
}

}  // namespace kdsm::io
