#pragma once
// Enclosed volume of an open garment (DESIGN.md §10; the paper's Table 3): the mesh's
// boundary loops (neck, waist, sleeves for the shirt) are capped by fans around each loop's
// centroid — the same cap triangles every frame, the centroid recomputed from the frame's
// loop vertices — and the signed volume of the closed surface is summed in double,
// Σ det(a, b, c) / 6 over the triangles and caps.
#include <cstdint>
#include <span>
#include <vector>

namespace kdsm::eval {

// The boundary loops of a triangle mesh (#F×3): every edge used by one triangle, chained,
// each loop in the direction its triangles traverse it. Throws kdsm::Error (stage "eval",
// kInput) when the boundary is not a set of simple loops (a vertex with two boundary edges
// leaving it).
std::vector<std::vector<uint32_t>> boundary_loops(std::span<const uint32_t> triangles);

class CappedVolume {
 public:
  explicit CappedVolume(std::span<const uint32_t> triangles);
  size_t num_loops() const { return loops_.size(); }
  // |signed volume| of the capped surface over vertices #V×3 (the units cubed).
  double operator()(std::span<const float> vertices) const;

 private:
  std::vector<uint32_t> triangles_;
  std::vector<std::vector<uint32_t>> loops_;
};

}  // namespace kdsm::eval
