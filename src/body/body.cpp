#include "body/body.h"

#include <algorithm>
#include <cmath>

namespace kdsm::body {

std::array<float, 6> bounds(const BodyMesh& mesh) {
  std::array<float, 6> b = {INFINITY, INFINITY, INFINITY, -INFINITY, -INFINITY, -INFINITY};
  for (size_t v = 0; v < mesh.num_vertices(); ++v) {
    for (int c = 0; c < 3; ++c) {
      b[size_t(c)] = std::min(b[size_t(c)], mesh.vertices[3 * v + size_t(c)]);
      b[size_t(c) + 3] = std::max(b[size_t(c) + 3], mesh.vertices[3 * v + size_t(c)]);
    }
  }
  return b;
}

}  // namespace kdsm::body
