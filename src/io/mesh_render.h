#pragma once
// A small software renderer for looking at results as PNG: orthographic, z-buffered,
// two-sided Lambert shading (a head light plus ambient) with flat per-triangle normals.
//
// Model frame: metres, Y up, the character faces +Z, its left at +X. Images are RGB bytes,
// height × width × 3, rows top to bottom, Y up on screen. Pixel (i, j) samples the point
// (i + ½, j + ½) in pixel units; a triangle covers the pixel centres strictly inside it, and
// those on its top or left edges (the Direct3D top-left rule, on vertices snapped to 1/256
// pixel), so a mesh's triangles sharing an edge leave no gap and cover no pixel twice.
#include <array>
#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

namespace kdsm::io {

struct RenderMesh {
  std::span<const float> vertices;               // #V×3 positions, metres, model frame
  std::span<const uint32_t> triangles;           // #F×3 vertex indices (either winding: two-sided)
  std::array<uint8_t, 3> colour{200, 200, 200};  // RGB, used without vertex_colours
  std::span<const float> vertex_colours = {};    // optional #V×3 RGB in 0..1, overrides colour;
                                                 // interpolated across each triangle
};

// Where the camera stands, looking at the origin along the opposite axis, Y up on screen:
//   kFront  from +Z: image right is +X (the character's left)
//   kBack   from −Z: image right is −X
//   kLeft   from +X (the character's left side): image right is −Z (its back)
//   kRight  from −X: image right is +Z
enum class View { kFront, kBack, kLeft, kRight };

struct RenderSettings {
  uint32_t height = 512;  // image height in pixels (> 0)
  double margin = 0.05;   // empty border on each side, as a fraction of the height, [0, ½)
  std::array<uint8_t, 3> background{255, 255, 255};
};

// The projection shared by everything drawn in one image. All meshes are framed together:
// the scale comes from their common 3D bounds (the Y extent fills the height less the
// margins, unless X or Z is over 4 times taller than Y), so it is the same for every view of
// the same meshes and settings; the width follows the view's horizontal extent.
struct RenderFrame {
  View view = View::kFront;
  uint32_t width = 0, height = 0;     // pixels
  double scale = 0;                   // pixels per metre
  double centre_u = 0, centre_v = 0;  // screen-axis coordinates (metres) of the image centre

  // Pixel position {x right, y down, depth towards the camera in metres} of the model-frame
  // point p (metres). Every vertex of the framed meshes lands in [0, width] × [0, height].
  std::array<double, 3> to_pixel(const std::array<float, 3>& p) const;
};

// The frame render_meshes uses. Throws kdsm::Error("render", kInput) on bad input: a
// vertices/triangles/vertex_colours size that is not a multiple of 3 (or vertex_colours not
// #V×3), an index ≥ #V, a non-finite vertex or vertex colour, height 0, margin outside [0, ½).
RenderFrame render_frame(std::span<const RenderMesh> meshes, View view,
                         const RenderSettings& settings);

// Renders the meshes from `view`: returns height × width × 3 RGB bytes and sets *width and
// *height (pixels). Nearest surface to the camera wins; pixels nothing covers get the
// background. No vertices at all gives a background image height × height. Errors as
// render_frame.
std::vector<uint8_t> render_meshes(std::span<const RenderMesh> meshes, View view,
                                   const RenderSettings& settings, uint32_t* width,
                                   uint32_t* height);

// The fill rule made visible: how many triangles (over all meshes, no depth test) cover each
// pixel centre, height × width counts, rows top to bottom. For tests.
std::vector<uint32_t> render_coverage(std::span<const RenderMesh> meshes, View view,
                                      const RenderSettings& settings, uint32_t* width,
                                      uint32_t* height);

// Renders each of `views` (at least one) and writes them side by side, left to right, into
// one PNG at `path`, atomically. The views share a scale (see RenderFrame). Errors as
// render_frame, kIo when the file cannot be written.
void write_render_png(const std::filesystem::path& path, std::span<const RenderMesh> meshes,
                      std::span<const View> views, const RenderSettings& settings);

// Per-vertex scalar → colour for error colouring: a viridis-like sequential map (dark purple
// at lo, through blue, teal and green, to yellow at hi), piecewise linear through 11 samples
// (t = 0, 0.1, …, 1) of matplotlib's viridis. values: #V scalars; those outside [lo, hi]
// clamp, NaN maps to mid grey. Returns #V×3 RGB in 0..1 (for RenderMesh::vertex_colours).
// Throws kdsm::Error("render", kInput) unless lo and hi are finite with lo ≤ hi (lo == hi
// maps everything to the lo colour).
std::vector<float> colour_map(std::span<const float> values, float lo, float hi);

}  // namespace kdsm::io
