#pragma once
// Delta mush (Mancewicz et al. 2014, "Delta Mush: smoothing deformations while preserving
// detail"): the skinned collision body with linear blend skinning's folds smoothed away and
// its rest detail kept. Linear blend skinning pleats the skin where a joint turns far (the
// front of the mannequin's shoulder folds into ~2 mm pleats with the arm forward and down:
// bench/RESULTS.md, issue 18 fourth part), and cloth lying on pleats crosses their flaps.
//
// At rest: the rest mesh x⁰ smoothed k times, S(x⁰), and each vertex's detail
// δᵢ = x⁰ᵢ − S(x⁰)ᵢ. Per pose: the skinned mesh x smoothed the same k times, and each vertex
// put back at S(x)ᵢ + Rᵢ δᵢ, Rᵢ the rotation that best takes vertex i's ring of neighbours in
// S(x⁰) onto its ring in S(x) (Kabsch: the polar factor of the ring's covariance). The rest
// pose is reproduced exactly; a deformation's pleats finer than the smoothing's reach come
// out smoothed.
//
// Smoothing: k Jacobi passes of xᵢ ← ½ xᵢ + ½ mean of its neighbours (the mesh's edges),
// boundary vertices too. Separate pieces stay separate (they share no edge).
#include <cstdint>
#include <span>
#include <vector>

namespace kdsm::sim {

class DeltaMush {
 public:
  // rest #V×3 and triangles #F×3 over it; iterations ≥ 0 (0: the identity).
  DeltaMush(std::span<const float> rest, std::span<const uint32_t> triangles, int iterations);
  int iterations() const { return iterations_; }
  // skinned (#V×3) → the mushed positions, in place.
  void apply(std::span<float> skinned) const;

 private:
  void smooth(std::vector<double>& x) const;

  int iterations_;
  std::vector<uint32_t> start_, neighbours_;  // CSR, each vertex's neighbours sorted
  std::vector<double> smoothed_rest_, delta_;  // #V×3: S(x⁰), x⁰ − S(x⁰)
};

}  // namespace kdsm::sim
