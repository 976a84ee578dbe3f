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

class CappedVolume {
 public:
  // The loops are the cloth's boundary (mesh/topology.h): throws kdsm::Error (stage "eval",
  // kInput) for triangles that are not a manifold surface or whose boundary is not a set
  // of simple loops.
  explicit CappedVolume(std::span<const uint32_t> triangles);
  size_t num_loops() const { return loops_.size(); }
  // |signed volume| of the capped surface over vertices #V×3 (the units cubed).
  double operator()(std::span<const float> vertices) const;

 private:
  std::vector<uint32_t> triangles_;
  std::vector<std::vector<uint32_t>> loops_;
};

}  // namespace kdsm::eval
