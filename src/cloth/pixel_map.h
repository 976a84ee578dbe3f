#pragma once
// Front/back pixel coordinates of a cloth rest mesh (Jin et al.'s representation, DESIGN.md
// §8): each vertex goes to the front image when its area-weighted normal has z ≥ 0 (the
// character faces +Z), else to the back image; both sides are projected orthographically
// along z with one scale, aspect kept, centred, `padding` pixels from the border; the back
// image is mirrored in x so it shows the shirt as seen from behind. Rows grow downwards
// (pixel y = 0 at the top).
#include <cstdint>
#include <span>
#include <vector>

namespace kdsm::cloth {

struct PixelMap {
  uint32_t resolution = 128;  // both images are resolution × resolution
  std::vector<uint8_t> side;  // #V: 0 front, 1 back
  std::vector<float> pixel;   // #V×2: (column, row) in pixels, continuous
};

PixelMap make_pixel_map(std::span<const float> vertices, std::span<const uint32_t> triangles,
                        uint32_t resolution = 128, float padding = 2.0f);

// The OBJ texture coordinates of a pixel map: one atlas with the front image on the left
// half and the back on the right, u = (side + column / R) / 2, v = 1 − row / R.
std::vector<float> atlas_uv(const PixelMap& map);

}  // namespace kdsm::cloth
