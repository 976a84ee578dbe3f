#pragma once
// Pixel images (Jin et al.; DESIGN.md §8): per-vertex 3-vectors (e.g. the displacement d)
// rasterised into a front and a back image with barycentric interpolation — 6 channels,
// 0–2 front, 3–5 back — and read back at each vertex bilinearly.
//
// Encoding rasterises every triangle with a vertex on a side into that side's image, using
// all three vertices' projections onto that side (a seam triangle is drawn in both), with
// a depth test (nearest to that side's viewer wins). Pixel centres are at (i + ½, j + ½).
// A vertex whose own pixel no triangle covers (edge-on triangles at the silhouette) is
// splatted into it, so every vertex reads at least its own pixel.
// Decoding reads a vertex's own side bilinearly over covered pixels only.
#include <cstdint>
#include <filesystem>
#include <span>
#include <string_view>
#include <vector>

#include "cloth/pixel_map.h"

namespace kdsm::cloth {

struct PixelImage {
  uint32_t resolution = 0;
  std::vector<float> data;    // 6 × R × R, channel-major (c, row, column)
  std::vector<uint8_t> mask;  // 2 × R × R: 1 where the side's image is covered
};

// values: #V×3. vertices: the rest mesh the map was made from (for the depth test).
PixelImage encode_pixels(const PixelMap& map, std::span<const float> vertices,
                         std::span<const uint32_t> triangles, std::span<const float> values);
// #V×3 values read back at the vertices.
std::vector<float> decode_pixels(const PixelMap& map, const PixelImage& image);
// The sides' coverage of a mesh's images (the mask of any encoding of it, 2×R×R): the
// pixels a network's images are trained on (dataset mask.npy).
std::vector<uint8_t> coverage_mask(const PixelMap& map, std::span<const float> vertices,
                                   std::span<const uint32_t> triangles);

// Front and back side by side, each side's 3 channels shown as RGB over [−range, range]
// (0 maps to mid grey), uncovered pixels white, scaled up `zoom` times. range 0: the
// largest |value| in the image. Below them a legend: "front" and "back" under the sides,
// and for each channel x, y, z a colour bar of the colours that channel alone takes from
// −range to +range (the others at 0), ticked and labelled at −range, 0 and +range;
// `units` (e.g. "m", "cm") labels the values. The images sit at the top left; the canvas
// is widened when the legend needs more room than two tiny images give.
// Returns height × width × 3 RGB bytes, rows top to bottom; width and height out.
std::vector<uint8_t> render_pixel_preview(const PixelImage& image, float range, uint32_t zoom,
                                          uint32_t* width, uint32_t* height,
                                          std::string_view units = "m");
// render_pixel_preview written as a PNG, atomically.
void write_pixel_preview(const std::filesystem::path& path, const PixelImage& image,
                         float range = 0.0f, uint32_t zoom = 3, std::string_view units = "m");

}  // namespace kdsm::cloth
